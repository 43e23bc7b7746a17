"""Type stubs of the `adacred` extension module (PyO3). See `help(adacred.<name>)`."""

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union, final

import numpy as np
import numpy.typing as npt

__version__: str
__all__ = [
    "AdacredError", "Dataset", "LearnResult", "Recovery", "ci_test", "default_config", "dsep",
    "errata", "generate", "learn_masks", "load", "recover", "score", "truth", "__version__",
]

_PathLike = Union[str, "os.PathLike[str]"]
#: masks in the masks.json schema: g_to_g (d, d), a_to_g (d, m), r_to_g (d,), g_to_r (d,),
#: a_to_r (m,), g_to_o (d,), policy (m, d) optional; lists or numpy arrays of 0/1.
_MasksLike = Union[Mapping[str, Any], _PathLike, "Dataset", "Recovery", "LearnResult"]
_Masks = Dict[str, npt.NDArray[np.int64]]
#: {"episode": COL?, "t": COL?, "g": [COL, ...], "a": [COL, ...], "r": COL} or a schema JSON path
_SchemaLike = Union[Mapping[str, Any], _PathLike]
#: a Dataset, a dataset directory / trajectories .csv / .npy path, or a 2-D array-like
_DataLike = Union["Dataset", _PathLike, npt.ArrayLike, Any]
#: one variable "g3@4" (or a comma list) or a sequence of them
_VarsLike = Union[str, Sequence[str]]

class AdacredError(ValueError):
    """An error reported by adacred, carrying the Rust library's message."""

@final
class Dataset:
    """Trajectories of a latent MDP with their truth when known (a dataset directory in memory)."""

    @property
    def trajectories(self) -> npt.NDArray[np.float64]:
        """(rows, 2 + d + m + 1): episode, t, g0.., a0.., r — trajectories.csv's columns (read-only)."""
    @property
    def columns(self) -> List[str]: ...
    @property
    def var_names(self) -> List[str]: ...
    @property
    def masks(self) -> Optional[_Masks]: ...
    @property
    def observations(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def g_min(self) -> Optional[List[int]]: ...
    @property
    def d(self) -> int: ...
    @property
    def m(self) -> int: ...
    @property
    def action_levels(self) -> Optional[int]: ...
    @property
    def n_rows(self) -> int: ...
    @property
    def n_episodes(self) -> int: ...
    @property
    def n_transitions(self) -> int: ...
    @property
    def config(self) -> Optional[Dict[str, Any]]: ...
    def save(self, path: _PathLike, format: str = "both", force: bool = False) -> List[str]:
        """Write the dataset directory `adacred generate --out path` writes."""
    @staticmethod
    def from_array(
        array: npt.ArrayLike,
        columns: Optional[Sequence[str]] = None,
        schema: Optional[_SchemaLike] = None,
    ) -> "Dataset":
        """A dataset from a 2-D array and its column names (canonical, or mapped by a schema)."""
    def __len__(self) -> int: ...

@final
class Recovery:
    """FullCI's estimate of the lagged structure (result of `recover`)."""

    @property
    def masks(self) -> _Masks: ...
    @property
    def graph(self) -> npt.NDArray[np.str_]:
        """Tigramite `graph`, `<U3` (N, N, 2): "-->" at [i, j, 1] for i@t-1 -> j@t."""
    @property
    def p_matrix(self) -> npt.NDArray[np.float64]: ...
    @property
    def val_matrix(self) -> npt.NDArray[np.float64]: ...
    @property
    def var_names(self) -> List[str]: ...
    @property
    def p_values(self) -> Dict[str, Any]: ...
    @property
    def adjusted_p_values(self) -> Dict[str, Any]: ...
    @property
    def effects(self) -> Dict[str, Any]: ...
    @property
    def metrics(self) -> Optional[Dict[str, Any]]: ...
    @property
    def test(self) -> str: ...
    @property
    def alpha(self) -> float: ...
    @property
    def correction(self) -> str: ...
    @property
    def conditioning(self) -> str: ...
    @property
    def n(self) -> int: ...
    @property
    def n_tests(self) -> int: ...
    def to_dict(self) -> Dict[str, Any]:
        """The object `adacred recover --json` prints."""

@final
class LearnResult:
    """Learned masks and credit routes (result of `learn_masks`)."""

    @property
    def masks(self) -> _Masks: ...
    @property
    def credit(self) -> Dict[str, Any]: ...
    @property
    def metrics(self) -> Optional[Dict[str, Any]]: ...
    @property
    def method(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]:
        """The object `adacred learn-masks --json` prints."""

def generate(
    seed: Optional[int] = None,
    config: Optional[Union[Mapping[str, Any], _PathLike]] = None,
    masks: Optional[_MasksLike] = None,
    no_cost_limit: bool = False,
    *,
    d: int = ...,
    m: int = ...,
    distractors: int = ...,
    reward_parents: int = ...,
    density_gg: float = ...,
    r_to_g: int = ...,
    policy_edges: int = ...,
    episodes: int = ...,
    horizon: int = ...,
    burn_in: int = ...,
    noise_scale: float = ...,
    stationary: bool = ...,
) -> Dataset:
    """Generate a dataset in memory: the arrays `adacred generate` writes for the same seed."""

def load(path: _PathLike, schema: Optional[_SchemaLike] = None) -> Dataset:
    """Load a dataset directory, a trajectories .csv / .npy, or own columns through a schema."""

def default_config() -> Dict[str, Any]:
    """The embedded default generator config (edit it, pass it as generate(config=...))."""

def truth(masks: _MasksLike, horizon: Optional[int] = None, force: bool = False) -> Dict[str, Any]:
    """g_min, compact, distractors, s_t and the Theorem 1 reports (corrected, paper, do)."""

def dsep(
    masks: _MasksLike,
    horizon: int,
    x: _VarsLike,
    y: _VarsLike,
    given: Optional[_VarsLike] = None,
    do_actions: bool = False,
) -> Tuple[bool, Optional[List[str]]]:
    """d-separation on the unrolled DBN; variables carry absolute times ("g3@4")."""

def recover(
    data: _DataLike,
    columns: Optional[Sequence[str]] = None,
    schema: Optional[_SchemaLike] = None,
    test: str = "fisher-z",
    alpha: float = 0.05,
    correction: str = "holm",
    conditioning: str = "full",
    preselect: Optional[float] = None,
    discretize: Optional[int] = None,
    seed: int = 0,
) -> Recovery:
    """FullCI recovery (corrected Theorem 2): the masks `adacred recover` finds."""

def ci_test(
    data: _DataLike,
    x: _VarsLike,
    y: _VarsLike,
    given: Optional[_VarsLike] = None,
    test: str = "fisher-z",
    alpha: float = 0.05,
    columns: Optional[Sequence[str]] = None,
    schema: Optional[_SchemaLike] = None,
    discretize: Optional[int] = None,
    seed: int = 0,
) -> Dict[str, Any]:
    """One CI test on the lagged view ("g1@-1" vs "g0@0"), as `adacred ci-test --json`."""

def learn_masks(
    data: _DataLike,
    method: str = "lasso",
    select: str = "stability",
    gamma: float = 0.5,
    confirm_alpha: float = 0.05,
    confirm: bool = True,
    seed: int = 0,
    folds: Optional[int] = None,
    steps: Optional[int] = None,
    columns: Optional[Sequence[str]] = None,
    schema: Optional[_SchemaLike] = None,
) -> LearnResult:
    """Lasso / masked world model masks and credit routes, as `adacred learn-masks --json`."""

def score(
    truth: _MasksLike,
    estimate: Optional[Union[Mapping[str, Any], npt.ArrayLike, "Recovery", "LearnResult", _PathLike, Sequence[Union[int, str]]]] = None,
    *,
    credit: Optional[Sequence[Union[int, str]]] = None,
    var_names: Optional[Union[Sequence[str], _PathLike]] = None,
    truth_names: Optional[Union[Sequence[str], _PathLike]] = None,
    format: Optional[str] = None,
) -> Dict[str, Any]:
    """Grade an estimate (masks dict, Tigramite graph array, credit list, file) as `adacred score --json`."""

def errata() -> List[Dict[str, Any]]:
    """The live errata catalogue (E1-E6), as `adacred errata --json`."""
