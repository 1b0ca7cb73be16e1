"""Suite studies: the registry (``crossval.studies.registry``) and the study modules.

See ``crossval.studies.registry`` for what a study is and how one is added.
"""

from crossval.studies.registry import REGISTRY, StudyType, study_type

__all__ = ["REGISTRY", "StudyType", "study_type"]
