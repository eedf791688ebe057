"""Type stubs of the native module (Rust, PyO3): the engine behind :mod:`sinterdem`."""
from typing import Any, Dict, List

class InputError(Exception):
    """Bad input; the message names the file, line, column and field."""
    file: str
    line: int
    column: int
    field: str
    reason: str

class RunError(Exception):
    """A failed run (a numerical blow-up, an I/O error)."""

def pipeline_text(path: str, overrides: List[str]) -> str: ...
def pipeline_info(path: str, overrides: List[str]) -> Dict[str, Any]: ...
def check(path: str, overrides: List[str]) -> Dict[str, Any]: ...
def run(path: str, overrides: List[str], out: str, threads: int, progress: bool) -> Dict[str, Any]: ...
