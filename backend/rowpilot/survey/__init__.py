"""Surveying a field by driving the robot to its defining positions (paper §3.1)."""

from rowpilot.survey.survey import (
    LABEL_MEANING,
    LABELS,
    FixQuality,
    Survey,
    SurveyBroken,
    SurveyError,
    SurveyNotFound,
    SurveyPoint,
    SurveyStore,
    average_samples,
)

__all__ = [
    "LABELS",
    "LABEL_MEANING",
    "FixQuality",
    "Survey",
    "SurveyBroken",
    "SurveyError",
    "SurveyNotFound",
    "SurveyPoint",
    "SurveyStore",
    "average_samples",
]
