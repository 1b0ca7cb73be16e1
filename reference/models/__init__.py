"""Analytic models of the column behind one base class, and their registry."""

from reference.models.base import AnalyticModel, TwoBarColumnModel
from reference.models.consistent import ConsistentModel
from reference.models.exact import ExactModel
from reference.models.linear import LinearModel
from reference.models.paper import PaperModel

#: name -> class, in the order reports list them
MODELS: dict[str, type[TwoBarColumnModel]] = {
    cls.name: cls for cls in (ExactModel, PaperModel, ConsistentModel, LinearModel)
}


def get_model(name: str) -> type[TwoBarColumnModel]:
    try:
        return MODELS[name]
    except KeyError:
        raise KeyError(f"unknown model {name!r}; known: {', '.join(MODELS)}") from None


__all__ = ["AnalyticModel", "TwoBarColumnModel", "MODELS", "get_model",
           "ExactModel", "PaperModel", "ConsistentModel", "LinearModel"]
