"""Stateless prediction: one scene whose agents bring their histories, or a batch of them."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Response

from service.api.deps import AUTHORIZED, Service
from service.api.encoding import OrjsonRoute, json_response
from service.api.problems import problem_responses
from service.api.routes.examples import example
from service.core.errors import REFUSALS_OF_SCENES
from service.schemas import BatchRequest, BatchResponse, PredictionResponse, PredictRequest

router = APIRouter(prefix="/v1", tags=["prediction"], dependencies=AUTHORIZED,
                   route_class=OrjsonRoute)


@router.post("/predict", response_model=PredictionResponse, operation_id="predict",
             summary="Stateless: each agent brings its own history",
             responses=problem_responses(*REFUSALS_OF_SCENES))
async def predict(service: Service, body: Annotated[PredictRequest, Body(openapi_examples={
        "eth": {"summary": "a real ETH scene (frame 4769, 9 pedestrians, 2 groups)",
                "value": example("eth_predict.json")}})]) -> Response:
    return await json_response(service, await service.predict(body))


@router.post("/batch", response_model=BatchResponse, operation_id="batch",
             summary="Score many scenes",
             responses=problem_responses(*REFUSALS_OF_SCENES))
async def batch(service: Service, body: BatchRequest) -> Response:
    return await json_response(service, await service.batch(body))
