"""External knowledge: the policy interface, validation, and the paper's programs."""

from .base import (
    FunctionPolicy,
    KnowledgeError,
    KnowledgePolicy,
    KnowledgeSet,
    knowledge_policy,
    validate_output,
)
from .fetch import FETCH_TASK_KNOWLEDGE, FetchProgram, fetch_knowledge
from .sets import (
    TASK_KNOWLEDGE,
    default_knowledge_names,
    knowledge_argument,
    knowledge_for,
    minigrid_knowledge,
    recorded_import_paths,
    recorded_knowledge,
    repeat_argument,
    resolve_knowledge,
)

__all__ = [
    "FETCH_TASK_KNOWLEDGE",
    "FetchProgram",
    "fetch_knowledge",
    "FunctionPolicy",
    "KnowledgeError",
    "KnowledgePolicy",
    "KnowledgeSet",
    "TASK_KNOWLEDGE",
    "default_knowledge_names",
    "knowledge_for",
    "knowledge_argument",
    "knowledge_policy",
    "minigrid_knowledge",
    "recorded_import_paths",
    "recorded_knowledge",
    "repeat_argument",
    "resolve_knowledge",
    "validate_output",
]
