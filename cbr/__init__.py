"""The CBR engine: the case base, the paper's measures and retrieval (paper §3–4).

from cbr import CaseBase, FastRetriever, Problem
base = CaseBase.load()
result = FastRetriever(base).retrieve(
    Problem.of("yellow", (0, 0), {"1": (-300, 0), "2": (200, 800)}, [(500, 0)])
)
result.retrieved.id, result.correspondence
"""

from cbr.casebase import CaseBase
from cbr.errors import CaseFileError, CBRError, ProblemError
from cbr.fast import FastRetriever
from cbr.measures import COST_THRESHOLD
from cbr.model import Action, Case, OpponentRegion, Problem
from cbr.reference import ReferenceRetriever
from cbr.retrieval import Candidate, Retrieval, Retriever

__all__ = [
    "COST_THRESHOLD",
    "Action",
    "CBRError",
    "Candidate",
    "Case",
    "CaseBase",
    "CaseFileError",
    "FastRetriever",
    "OpponentRegion",
    "Problem",
    "ProblemError",
    "ReferenceRetriever",
    "Retrieval",
    "Retriever",
]
