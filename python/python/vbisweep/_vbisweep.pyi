"""Types of the extension module (python/src/lib.rs); the package's API is vbisweep/__init__.py."""

from typing import Optional

__version__: str

class InputError(ValueError):
    file: Optional[str]
    key: Optional[str]
    value: Optional[str]
    expected: Optional[str]

class RunError(RuntimeError): ...

class Sweep:
    @staticmethod
    def load(path: str) -> "Sweep": ...
    @staticmethod
    def from_toml(text: str, path: str) -> "Sweep": ...
    @property
    def name(self) -> str: ...
    @property
    def scenarios(self) -> int: ...
    @property
    def file(self) -> str: ...
    def run(
        self,
        out: str,
        backend: str,
        precision: Optional[str],
        threads: int,
        cpu_engine: str,
        progress: bool,
        resume: bool,
        force: bool,
        chunk: Optional[int],
        format: str,
        allow_long: bool,
        histories: Optional[list[str]],
        sample_rate: Optional[float],
    ) -> None: ...
    def history_columns(self, scenario: int) -> list[str]: ...
    def history(self, scenario: int) -> tuple[list[str], int, bytes]: ...
    def converge(self, out: str, sample: int, tolerance: float, threads: int) -> None: ...
    def boundary(
        self,
        out: str,
        resolution: float,
        max_dt_halvings: int,
        p_loss: list[float],
        backend: str,
        precision: Optional[str],
        threads: int,
    ) -> None: ...
    def en1991(
        self, out: str, tolerance: float, refine: bool, backend: str, threads: int
    ) -> tuple[bool, bool]: ...

def modes(
    path: str, points: int
) -> tuple[list[float], list[str], float, int, list[float], bytes]: ...
