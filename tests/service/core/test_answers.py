"""The data plane's typed answers are the response models field for field and in order, so
what REST writes from them is what the schema documents (tests/service/test_api.py validates
real answers against the models)."""

from __future__ import annotations

import dataclasses

import pytest

from service import schemas
from service.core import answers

PAIRS = [(answers.ModelIdentity, schemas.ModelInfo), (answers.GoalAnswer, schemas.GoalOut),
         (answers.ModeAnswer, schemas.ModeOut), (answers.AgentAnswer, schemas.AgentPrediction),
         (answers.CandidateAnswer, schemas.CandidateOut),
         (answers.PredictionAnswer, schemas.PredictionResponse),
         (answers.BatchMetricsAnswer, schemas.BatchMetrics),
         (answers.BatchAnswer, schemas.BatchResponse)]


@pytest.mark.parametrize(("answer", "model"), PAIRS, ids=lambda c: c.__name__)
def test_each_answer_is_its_response_model_field_for_field(answer, model):
    fields = dataclasses.fields(answer)
    assert [f.name for f in fields] == list(model.model_fields)
    instance = answer(*[None for f in fields if f.default is dataclasses.MISSING])
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(instance, fields[0].name, None)
