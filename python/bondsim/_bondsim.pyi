# Stubs of the native module (python/src/lib.rs). Users call the typed wrappers of
# bondsim/__init__.py; these say what crosses the boundary: JSON text, and a transient's samples
# as little-endian f64 bytes.
from typing import List, Optional, Sequence, Tuple, Union

_Set = Tuple[str, Union[str, float]]
_Run = Tuple[str, bytes, bytes]

def version() -> str: ...

class NativeModel:
    file: str
    text: str
    @staticmethod
    def load(path: str) -> NativeModel: ...
    @staticmethod
    def from_text(text: str, dir: Optional[str] = None, file: str = "<text>") -> NativeModel: ...
    def check(self) -> Tuple[str, bool]: ...
    def summary(self) -> str: ...
    def run(
        self,
        analysis: Optional[str] = None,
        variant: Optional[str] = None,
        sets: Sequence[_Set] = (),
        audit: bool = False,
    ) -> _Run: ...
    def target(self, name: str, variants: Optional[List[str]] = None, sets: Sequence[_Set] = ()) -> str: ...
    def sweep(self, name: str, variants: Optional[List[str]] = None, sets: Sequence[_Set] = (), shard: Optional[Tuple[int, int]] = None) -> str: ...
    def study_points(self, name: str, shard: Optional[Tuple[int, int]] = None) -> str: ...
    def modes(
        self,
        variant: Optional[str] = None,
        sets: Sequence[_Set] = (),
        about: Optional[str] = None,
        count: Optional[int] = None,
        near: Optional[float] = None,
    ) -> str: ...
    def response(
        self,
        input: str,
        outputs: List[str],
        lo: float = 1.0,
        hi: float = 1000.0,
        points: int = 200,
        variant: Optional[str] = None,
        sets: Sequence[_Set] = (),
    ) -> str: ...
    def equations(self, reduced: bool = False, variant: Optional[str] = None) -> str: ...
    def draw(self, view: str = "circuit", variant: Optional[str] = None, sets: Sequence[_Set] = ()) -> str: ...
    def compile_analysis(
        self, analysis: str, variant: Optional[str] = None, sets: Sequence[_Set] = ()
    ) -> NativeCompiled: ...

class NativeCompiled:
    analysis: str
    variant: Optional[str]
    def parameters(self) -> List[Tuple[str, str]]: ...
    def run(self, sets: Sequence[_Set], samples: bool = True) -> _Run: ...
