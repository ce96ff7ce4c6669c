"""Every predictor by name, in one place: the baselines, the network families (the real-data
model ``sfmgnet`` and the paper's ``sfmgnet-synthetic``, each with its ablations), the exported
graph (``sfmgnet-onnx``), under the honest rollout or the paper's teacher-forced protocol.

torch is imported only for the predictors that run in it (the network families, sfmg): cv,
cv3, cv-spread and sfmgnet-onnx start without it (a 2-core machine spends seconds on it).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from sfmgnet.contract import DEFAULT_GOAL_SOURCE
from sfmgnet.evaluate.predictors import ConstantVelocity, Predictor, constant_velocity_baselines
from sfmgnet.model_card import SHIPPED_MODEL
from sfmgnet.uncertainty import SpreadCalibration, load_spread_calibration, spread_path_for

if TYPE_CHECKING:
    from sfmgnet.evaluate.network_predictor import SFMGNetPredictor

#: Default location of the shipped weights: the real-data model, and the paper's
#: synthetic-trained model kept as a labelled baseline.
DEFAULT_MODEL = Path("models/sfmgnet.pt")
DEFAULT_SYNTHETIC_MODEL = Path("models/sfmgnet-synthetic.pt")
#: Predictor name suffix → module mask (Table 2's ablations; "" is the full model).
ABLATION_SUFFIXES = {"": "full", "-att": "att", "-abr": "abr", "-abrpr": "abrpr"}
#: The forces-off ablation, named on request (``sfmgnet-kinematic``); not in Table 2.
KINEMATIC_SUFFIX = "-kinematic"
#: Every predictor name suffix a network family has → its module mask.
ALL_SUFFIXES = {**ABLATION_SUFFIXES, KINEMATIC_SUFFIX: "kinematic"}


class PredictorError(ValueError):
    """A predictor could not be built: ``parameter`` names the input at fault (``names``,
    ``model``, ``synthetic_model`` or ``onnx_model``)."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(message)
        self.parameter = parameter


def network_predictors(model: Path, goal_source: str | None = None,
                       teacher_forced: bool = False, prefix: str = "sfmgnet"
                       ) -> dict[str, SFMGNetPredictor]:
    """``prefix`` and its ablations ``prefix``-att, -abr, -abrpr, -kinematic, all from the
    weights at ``model``, as honest rollouts or (``teacher_forced``) under the paper's
    protocol; ``goal_source`` None: the one the model's card names (chosen on validation),
    else ``contract.DEFAULT_GOAL_SOURCE``."""
    from sfmgnet.evaluate.network_predictor import SFMGNetPredictor
    from sfmgnet.evaluate.teacher_forced import TeacherForcedSFMGNet
    from sfmgnet.nn.weights import load_network, training_card

    goal_source = goal_source or training_card(model).get("goal_source", DEFAULT_GOAL_SOURCE)
    net = load_network(model)
    if teacher_forced and net.architecture != "synthetic":
        raise ValueError(f"{model}: the teacher-forced protocol is the paper's, defined for "
                         "its synthetic-trained model only")
    if teacher_forced:
        return {prefix + suffix: TeacherForcedSFMGNet(net, prefix + suffix, ablation,
                                                      goal_source=goal_source)
                for suffix, ablation in ALL_SUFFIXES.items()}
    spread = spread_calibration_of(model)
    return {prefix + suffix: SFMGNetPredictor(net, prefix + suffix, ablation,
                                              goal_source=goal_source, spread=spread)
            for suffix, ablation in ALL_SUFFIXES.items()}


def spread_calibration_of(model: Path) -> SpreadCalibration | None:
    """The spread calibration beside the weights ``model`` (``sfmgnet calibrate-spread``),
    None if there is none."""
    path = spread_path_for(model)
    return load_spread_calibration(path) if path.is_file() else None


def build_predictors(names: Sequence[str], protocol: str = "rollout",
                     goal_source: str | None = None, model: Path = DEFAULT_MODEL,
                     synthetic_model: Path = DEFAULT_SYNTHETIC_MODEL,
                     onnx_model: Path = SHIPPED_MODEL, engine_calls: int | None = None
                     ) -> tuple[list[Predictor], dict[str, list[str]]]:
    """The predictors ``names``, in order, and the real scenes each was trained on.

    ``engine_calls``: graph calls the ONNX engine runs at once (None: one per usable CPU, at
    most 4; a Ray actor that holds one CPU passes 1).

    Raises:
        PredictorError: an unknown name (for ``protocol``), or weights that do not load.
    """
    teacher_forced = protocol == "teacher-forced"
    known: dict[str, Predictor] = {}
    if teacher_forced:
        from sfmgnet.evaluate.teacher_forced import TeacherForcedConstantVelocity

        known["cv"] = TeacherForcedConstantVelocity()
    else:
        known.update(constant_velocity_baselines())
        if {"sfmg", "sfmg-heading"} & set(names):
            from sfmgnet.evaluate.sfmg_baseline import baseline_predictors

            known.update(baseline_predictors())
    families = {"sfmgnet": ("model", model), "sfmgnet-synthetic": ("synthetic_model",
                                                                    synthetic_model)}
    family_of = {prefix + suffix: prefix for prefix in families for suffix in ALL_SUFFIXES}
    seen: dict[str, list[str]] = {}
    for prefix in dict.fromkeys(family_of[n] for n in names if n in family_of):
        parameter, path = families[prefix]
        try:
            known.update(network_predictors(path, goal_source, teacher_forced, prefix))
        except (FileNotFoundError, ValueError) as error:
            raise PredictorError(parameter, str(error)) from error
        from sfmgnet.nn.weights import training_scenes

        for suffix in ALL_SUFFIXES:
            seen[prefix + suffix] = training_scenes(path)
    if "sfmgnet-onnx" in names and not teacher_forced:
        from sfmgnet.engine import Engine
        from sfmgnet.evaluate.graph_predictor import SFMGNetONNXPredictor

        try:
            # Its calls hold many scenes each: ONNX Runtime runs them, never a compiled bucket.
            engine = Engine(onnx_model, threads=1, warm_up=False, compiled=False,
                            parallel_calls=engine_calls)
        except (FileNotFoundError, ValueError) as error:
            raise PredictorError("onnx_model", str(error)) from error
        known["sfmgnet-onnx"] = SFMGNetONNXPredictor(
            engine, goal_source=goal_source or engine.card.goal_source)
        seen["sfmgnet-onnx"] = list(engine.card.training_scenes)
    if "cv-spread" in names and not teacher_forced:
        try:
            spread = spread_calibration_of(model)
        except ValueError as error:
            raise PredictorError("model", str(error)) from error
        if spread is None:
            raise PredictorError("model", f"cv-spread: {spread_path_for(model)} does not exist "
                                 f"(run `sfmgnet calibrate-spread --model {model}`)")
        known["cv-spread"] = ConstantVelocity("cv-spread", 1, spread.cv_spread_mps)
        seen["cv-spread"] = list(spread.scenes)
    if unknown := [name for name in names if name not in known]:
        every = [*known, *(n for n in [*family_of, "sfmg", "sfmg-heading", "sfmgnet-onnx",
                                        "cv-spread"]
                           if n not in known)]
        raise PredictorError("names", f"unknown {', '.join(unknown)} under the {protocol} "
                             f"protocol; known: {', '.join(every)}")
    return [known[name] for name in names], seen
