"""bondsim from Python: electro-mechanical network models (JSON) checked, run and studied.

    import bondsim
    m = bondsim.load("models/clipper/ch5.json")
    r = m.run("steady", variant="springs", set={"V": "5 V"})
    r.measures["P"], r.outputs["motor.w"], r.units["motor.w"]

Every number is the one `bondsim run` prints or writes for the same request, to the last digit:
the native module (`bondsim._bondsim`, Rust) calls the library along the CLI's path. The GIL is
released while bondsim works. A mistake in the model, or a run that fails, raises `ModelError`
with its diagnostics. docs/python.md is the guide.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _bondsim

__all__ = [
    "Audit",
    "AuditLine",
    "Compiled",
    "Diagnostic",
    "Measure",
    "Mode",
    "ModeSet",
    "Model",
    "ModelError",
    "Response",
    "Result",
    "SVG",
    "Table",
    "TargetResult",
    "load",
    "loads",
]

__version__ = _bondsim.version()

#: A parameter value: text with its unit as `--set` takes it ("5 V", "1.5 kN/m"), or a number
#: in SI units (5.0 for 5 V).
Value = Union[str, float, int]


@dataclass(frozen=True)
class Diagnostic:
    """One finding of the checks, as `bondsim check --json` reports it."""

    code: str
    severity: str
    message: str
    path: Optional[str] = None
    line: Optional[int] = None
    column: Optional[int] = None
    help: Optional[str] = None
    notes: Tuple[str, ...] = ()
    file: Optional[str] = None

    @classmethod
    def _from_json(cls, d: Mapping[str, Any]) -> "Diagnostic":
        return cls(
            code=d["code"],
            severity=d["severity"],
            message=d["message"],
            path=d.get("path"),
            line=d.get("line"),
            column=d.get("column"),
            help=d.get("help"),
            notes=tuple(d.get("notes", ())),
            file=d.get("file"),
        )

    def __str__(self) -> str:
        """As `bondsim check` renders it, without the source line."""
        text = f"{self.severity}[{self.code}]: {self.message}"
        if self.path and self.path.startswith("--"):
            # A value given in the call (`set=`), which the CLI takes on its command line.
            text += f"\n --> the call's values ({self.path})"
        elif self.line is not None:
            where = f"{self.file or 'the model'}:{self.line}:{self.column}"
            text += f"\n --> {where}" + (f" ({self.path})" if self.path else "")
        for n in self.notes:
            text += f"\n  = note: {n}"
        if self.help:
            text += f"\n  = help: {self.help}"
        return text


class ModelError(Exception):
    """The model (or a run of it) has a mistake; `diagnostics` says which, where and how to fix it."""

    def __init__(self, message: str, diagnostics: Sequence[Diagnostic] = ()):
        super().__init__(message)
        self.message = message
        self.diagnostics: List[Diagnostic] = list(diagnostics)

    def __str__(self) -> str:
        """Every diagnostic as `bondsim check` renders it (the message alone when there is none)."""
        if not self.diagnostics:
            return self.message
        return "\n".join(str(d) for d in self.diagnostics)


def _model_error(message: str, diagnostics_json: str) -> ModelError:
    """Called by the native module to make the exception it raises."""
    return ModelError(message, [Diagnostic._from_json(d) for d in json.loads(diagnostics_json)])


def _number(v: Any) -> float:
    """A value as `bondsim run --json` writes it: null (never computed), "NaN", "inf", a number."""
    if v is None:
        return math.nan
    return float(v)


def _sets(values: Optional[Mapping[str, Value]]) -> List[Tuple[str, Union[str, float]]]:
    out: List[Tuple[str, Union[str, float]]] = []
    for name, v in (values or {}).items():
        if isinstance(v, bool) or not isinstance(v, (str, int, float, np.floating, np.integer)):
            raise TypeError(
                f"the value of {name!r} is {type(v).__name__}: give text with a unit ('5 V') "
                "or a number in SI units"
            )
        out.append((str(name), v if isinstance(v, str) else float(v)))
    return out


@dataclass(frozen=True)
class Measure:
    """A measure's value (SI; NaN when its window never completed), unit and window [s]."""

    name: str
    value: float
    unit: str
    stat: str
    start: float
    end: float
    complete: bool


def _measures(items: Sequence[Mapping[str, Any]]) -> Dict[str, Measure]:
    return {
        m["name"]: Measure(
            m["name"], _number(m["value"]), m["unit"], m["stat"], m["from"], m["to"], m["complete"]
        )
        for m in items
    }


@dataclass(frozen=True)
class AuditLine:
    component: str
    kind: str
    role: str
    #: Mean power [W]: delivered for a source, taken for the others.
    power: float
    #: Share of the supplied power [%].
    share: float
    #: A storage element's energy taken in and given back per period (or over the run) [J].
    exchanged: Optional[float]
    #: A converter's losses part by part: (what, power [W]).
    parts: Tuple[Tuple[str, float], ...]


class Audit:
    """The energy audit of one run (`bondsim run --audit`): every component's mean power over
    the measures' window, and the balance."""

    def __init__(self, d: Mapping[str, Any]):
        self.variant: Optional[str] = d.get("variant")
        self.start: float = _number(d["from"])
        self.end: float = _number(d["to"])
        self.window: str = d["window"]
        self.periods: Optional[int] = d.get("periods")
        self.supplied: float = _number(d["supplied"])
        self.taken: float = _number(d["taken"])
        self.balance: float = _number(d["balance"])
        self.lines: List[AuditLine] = [
            AuditLine(
                line["component"],
                line["kind"],
                line["role"],
                _number(line["power"]),
                100.0 * _number(line["power"]) / self.supplied if self.supplied else math.nan,
                None if line.get("exchanged") is None else float(line["exchanged"]),
                tuple((p["what"], _number(p["power"])) for p in line.get("parts", ())),
            )
            for line in d["lines"]
        ]

    def to_pandas(self):
        """One row per component: kind, role, power [W], share [%], exchanged [J]."""
        import pandas as pd

        df = pd.DataFrame(
            [(a.component, a.kind, a.role, a.power, a.share, a.exchanged) for a in self.lines],
            columns=["component", "kind", "role", "power", "share", "exchanged"],
        )
        df.attrs["units"] = {"power": "W", "share": "%", "exchanged": "J"}
        return df

    def __repr__(self) -> str:
        rows = [f"energy audit of {self.variant or 'the base model'}, mean power over {self.window}:"]
        for a in self.lines:
            rows.append(f"  {a.component:<16} {a.role:<11} {a.power:>14.6g} W {a.share:>8.2f} %")
        rows.append(
            f"  supplied {self.supplied:.6g} W = taken {self.taken:.6g} W + {self.balance:.3g} W"
        )
        return "\n".join(rows)


class Result:
    """One transient run: the outputs at every sample (NumPy arrays, SI units), the measures,
    and what the run did (`periodic`, `stats`, `warnings`)."""

    def __init__(self, meta: str, times: bytes, rows: bytes):
        d = json.loads(meta)
        self.analysis: str = d["analysis"]["name"]
        self.settings: Dict[str, Any] = d["analysis"]
        self.variant: Optional[str] = d["variant"]
        self.columns: List[str] = list(d["columns"])
        #: The sample times [s].
        self.time: np.ndarray = np.frombuffer(times, dtype="<f8").copy()
        table = np.frombuffer(rows, dtype="<f8").reshape(len(self.time), len(self.columns))
        #: Each output's samples, by name (`motor.w`).
        self.outputs: Dict[str, np.ndarray] = {
            c: np.ascontiguousarray(table[:, k]) for k, c in enumerate(self.columns)
        }
        #: The unit of `t` and of each output.
        self.units: Dict[str, str] = {"t": "s", **dict(zip(self.columns, d["units"]))}
        self.measure_info: Dict[str, Measure] = _measures(d["measures"])
        #: Each measure's value in SI units (Hz for a frequency).
        self.measures: Dict[str, float] = {k: m.value for k, m in self.measure_info.items()}
        self.audit: Optional[Audit] = Audit(d["audit"]) if d.get("audit") else None
        self.periodic: Optional[Dict[str, Any]] = d.get("periodic")
        self.stats: Dict[str, Any] = d["stats"]
        self.warnings: List[str] = list(d["warnings"])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.time if name == "t" else self.outputs[name]

    def to_pandas(self):
        """The samples as a DataFrame (`t` and each output); units in `df.attrs["units"]`."""
        import pandas as pd

        df = pd.DataFrame({"t": self.time, **self.outputs})
        df.attrs["units"] = dict(self.units)
        return df

    def __repr__(self) -> str:
        ms = ", ".join(f"{k}={v:.6g} {self.measure_info[k].unit}" for k, v in self.measures.items())
        return (
            f"<bondsim.Result {self.analysis!r} variant={self.variant or 'base'}: "
            f"{len(self.time)} samples of {len(self.columns)} outputs; {ms}>"
        )


class Table:
    """A sweep's table, as `bondsim run --analysis SWEEP --out DIR` writes its CSV: one row per
    point in grid order (variants outermost); None where a point's run failed (`problems`)."""

    def __init__(self, d: Mapping[str, Any]):
        self.columns: List[str] = list(d["columns"])
        self.units: Dict[str, str] = dict(zip(self.columns, d["units"]))
        self.rows: List[Tuple[Any, ...]] = [
            tuple(c if k == 0 or c is None else float(c) for k, c in enumerate(r)) for r in d["rows"]
        ]
        self.problems: List[Optional[str]] = list(d["problems"])
        self.warnings: List[List[str]] = [list(w) for w in d["warnings"]]

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[Tuple[Any, ...]]:
        return iter(self.rows)

    def column(self, name: str, variant: Optional[str] = None) -> np.ndarray:
        """One column's values (NaN where missing), of one variant's rows when given."""
        k = self.columns.index(name)
        rows = [r for r in self.rows if variant is None or r[0] == variant]
        if k == 0:
            return np.array([r[0] for r in rows], dtype=object)
        return np.array([math.nan if r[k] is None else r[k] for r in rows], dtype=float)

    def to_pandas(self):
        import pandas as pd

        df = pd.DataFrame(self.rows, columns=self.columns)
        df.attrs["units"] = dict(self.units)
        return df

    def __repr__(self) -> str:
        return f"<bondsim.Table {len(self.rows)} rows: {', '.join(self.columns)}>"


@dataclass(frozen=True)
class TargetResult:
    """A target's solution for one variant: the parameter value found (SI; NaN when not
    converged) and every measure there."""

    variant: Optional[str]
    parameter: str
    unit: str
    value: float
    converged: bool
    iterations: List[Tuple[float, float]]
    measures: Dict[str, float]
    problem: Optional[str]
    warnings: List[str] = field(default_factory=list)


@dataclass(frozen=True)
class Mode:
    """One mode of the linearized model (`bondsim modes --json`)."""

    re: float
    im: float
    natural_hz: float
    damped_hz: float
    damping_ratio: float
    quality_factor: Optional[float]
    #: (state, magnitude relative to the largest, phase [rad]), largest first.
    shape: List[Tuple[str, float, float]]
    normalised: str
    amplitudes: List[Dict[str, Any]]


class ModeSet:
    """The modes found (`modes`), how (`solver`, `complete`), and what the linearization did to
    each non-smooth law (`linearization`: component -> note)."""

    def __init__(self, d: Mapping[str, Any]):
        self.t: float = d["t"]
        self.solver: str = d["solver"]
        self.states: int = d["states"]
        self.complete: bool = d["complete"]
        self.modes: List[Mode] = [
            Mode(
                _number(m["re"]),
                _number(m["im"]),
                _number(m["natural_hz"]),
                _number(m["damped_hz"]),
                _number(m["damping_ratio"]),
                m["quality_factor"],
                [tuple(s) for s in m["shape"]],
                m["normalised"],
                m["amplitudes"],
            )
            for m in d["modes"]
        ]
        self.linearization: Dict[str, str] = {n["component"]: n["note"] for n in d["linearization"]}

    def __len__(self) -> int:
        return len(self.modes)

    def __iter__(self) -> Iterator[Mode]:
        return iter(self.modes)

    def __getitem__(self, k: int) -> Mode:
        return self.modes[k]


class Response:
    """Frequency responses: at each frequency `hz`, each output's complex amplitude per unit
    input (`values[output]`), with magnitude and phase [deg] as `bondsim response` gives them."""

    def __init__(self, d: Mapping[str, Any]):
        self.input: str = d["input"]
        self.input_unit: str = d["input_unit"]
        self.hz: np.ndarray = np.array(d["hz"], dtype=float)
        self.values: Dict[str, np.ndarray] = {}
        self.magnitude: Dict[str, np.ndarray] = {}
        self.phase_deg: Dict[str, np.ndarray] = {}
        self.units: Dict[str, str] = {}
        for c in d["curves"]:
            pts = c["points"]
            self.values[c["output"]] = np.array(
                [complex(_number(p["re"]), _number(p["im"])) for p in pts]
            )
            self.magnitude[c["output"]] = np.array([_number(p["magnitude"]) for p in pts])
            self.phase_deg[c["output"]] = np.array([_number(p["phase_deg"]) for p in pts])
            self.units[c["output"]] = c["unit"]
        self.linearization: Dict[str, str] = {n["component"]: n["note"] for n in d["linearization"]}

    def to_pandas(self):
        import pandas as pd

        df = pd.DataFrame({"hz": self.hz, **self.values})
        df.attrs["units"] = {"hz": "Hz", **self.units}
        return df


class SVG:
    """A picture as SVG text; Jupyter shows it inline."""

    def __init__(self, text: str):
        self.text = text

    def _repr_svg_(self) -> str:
        return self.text

    def save(self, path: Union[str, os.PathLike]) -> None:
        with open(path, "w", encoding="utf-8") as f:
            f.write(self.text)

    def __str__(self) -> str:
        return self.text

    def __repr__(self) -> str:
        return f"<bondsim.SVG {len(self.text)} characters>"


class Compiled:
    """One transient of a model, checked once, to run many times with only parameter values
    changing (`Model.compile`). `run` gives what `Model.run` gives for the same values."""

    def __init__(self, native: "_bondsim.NativeCompiled"):
        self._native = native

    @property
    def analysis(self) -> str:
        return self._native.analysis

    @property
    def variant(self) -> Optional[str]:
        return self._native.variant

    @property
    def parameters(self) -> Dict[str, str]:
        """Each top-level parameter's SI unit (what a bare number given to `run` is in)."""
        return dict(self._native.parameters())

    def run(
        self, params: Optional[Mapping[str, Value]] = None, *, samples: bool = True, **values: Value
    ) -> Result:
        """Runs with these parameter values (floats in SI units; text with units allowed), as
        a dict or keywords. `samples=False` keeps only the measures (no output arrays to build or
        send; the numbers are the same)."""
        merged = dict(params or {})
        merged.update(values)
        return Result(*self._native.run(_sets(merged), samples))

    def __getstate__(self):
        raise TypeError(
            "a Compiled model is not sent between processes: send the model's path, analysis "
            "and variant, and compile once in each worker (docs/python.md, Dask)"
        )

    def __repr__(self) -> str:
        return f"<bondsim.Compiled {self.analysis!r} variant={self.variant or 'base'}>"


class Model:
    """A model file, read once. Each method compiles it with its variant and parameter values
    and runs what `bondsim` would for the same flags."""

    def __init__(self, native: "_bondsim.NativeModel"):
        self._native = native
        self._summary: Optional[Dict[str, Any]] = None

    @property
    def file(self) -> str:
        return self._native.file

    def _info(self) -> Dict[str, Any]:
        if self._summary is None:
            self._summary = json.loads(self._native.summary())
        return self._summary

    @property
    def name(self) -> str:
        return self._info()["name"]

    @property
    def parameters(self) -> Dict[str, str]:
        """Each top-level parameter's value as written in the file."""
        return {p["name"]: p["text"] for p in self._info()["parameters"]}

    @property
    def variants(self) -> List[str]:
        return list(self._info()["variants"])

    @property
    def analyses(self) -> Dict[str, str]:
        """Each analysis's kind (transient, target, sweep), in the file's order."""
        return {a["name"]: a["type"] for a in self._info()["analyses"]}

    def check(self) -> List[Diagnostic]:
        """Every error, warning and note of `bondsim check` (an empty list: nothing to say)."""
        items, _valid = self._native.check()
        return [Diagnostic._from_json(d) for d in json.loads(items)]

    def run(
        self,
        analysis: Optional[str] = None,
        variant: Optional[str] = None,
        set: Optional[Mapping[str, Value]] = None,
        *,
        audit: bool = False,
    ) -> Result:
        """Runs a transient (None: the model's first analysis), as `bondsim run --analysis A
        --variant V --set NAME=VALUE --csv FILE` does. `audit=True` is `--audit`: the audit's
        measures are added to the run (which can move the other measures in their last digits,
        as on the command line) and `Result.audit` holds the table."""
        return Result(*self._native.run(analysis, variant, _sets(set), audit))

    def compile(
        self,
        analysis: str,
        variant: Optional[str] = None,
        set: Optional[Mapping[str, Value]] = None,
    ) -> Compiled:
        """Checks the transient once (with this variant and base values), for many runs that
        change only parameter values: `c = m.compile("steady"); c.run({"k": 1500.0})`."""
        return Compiled(self._native.compile_analysis(analysis, variant, _sets(set)))

    def target(
        self,
        name: str,
        variants: Optional[Sequence[str]] = None,
        set: Optional[Mapping[str, Value]] = None,
    ) -> List[TargetResult]:
        """A target analysis, one result per variant (its own list, or `variants`)."""
        d = json.loads(
            self._native.target(name, None if variants is None else list(variants), _sets(set))
        )
        return [
            TargetResult(
                variant=r["variant"],
                parameter=d["parameter"],
                unit=d["unit"],
                value=_number(r["value"]),
                converged=r["converged"],
                iterations=[(it["parameter"], it["measure"]) for it in r["iterations"]],
                measures={k: m.value for k, m in _measures(r["measures"]).items()},
                problem=r["problem"],
                warnings=list(r["warnings"]),
            )
            for r in d["results"]
        ]

    def sweep(
        self,
        name: str,
        variants: Optional[Sequence[str]] = None,
        set: Optional[Mapping[str, Value]] = None,
        shard: Optional[Tuple[int, int]] = None,
    ) -> Table:
        """A sweep or Monte Carlo study, on all cores: its table, as the CLI's CSV holds it.
        `shard=(i, n)`: part i of n only (counted from 1), the rows `bondsim run --shard i/n`
        writes."""
        return Table(
            json.loads(
                self._native.sweep(
                    name, None if variants is None else list(variants), _sets(set), shard
                )
            )
        )

    def study_points(
        self, name: str, shard: Optional[Tuple[int, int]] = None
    ) -> List[Tuple[str, Dict[str, float]]]:
        """The points of a sweep or Monte Carlo study (of part `shard=(i, n)` only), in table
        order: (variant, {parameter: value in SI}). A Monte Carlo study's samples are drawn
        exactly as the CLI draws them, so mapping `Compiled.run` over them (on Dask, say) gives
        the study's rows."""
        return [(v, p) for v, p in json.loads(self._native.study_points(name, shard))]

    def modes(
        self,
        variant: Optional[str] = None,
        set: Optional[Mapping[str, Value]] = None,
        *,
        about: Optional[str] = None,
        count: Optional[int] = None,
        near: Optional[float] = None,
    ) -> ModeSet:
        """The modes of the model linearized about its start point (or where transient `about`
        ends), as `bondsim modes` finds them."""
        return ModeSet(json.loads(self._native.modes(variant, _sets(set), about, count, near)))

    def response(
        self,
        input: str,
        output: Union[str, Sequence[str]],
        *,
        lo: float = 1.0,
        hi: float = 1000.0,
        points: int = 200,
        variant: Optional[str] = None,
        set: Optional[Mapping[str, Value]] = None,
    ) -> Response:
        """The frequency response from the source `input` to `output` (`comp.var`, or several),
        about the start point, at `points` frequencies from `lo` to `hi` Hz (log-spaced)."""
        outputs = [output] if isinstance(output, str) else list(output)
        return Response(
            json.loads(
                self._native.response(input, outputs, lo, hi, points, variant, _sets(set))
            )
        )

    def equations(self, reduced: bool = False, variant: Optional[str] = None) -> str:
        """The equations as `bondsim equations [--reduced]` prints them."""
        return self._native.equations(reduced, variant)

    def draw(
        self,
        view: str = "circuit",
        variant: Optional[str] = None,
        set: Optional[Mapping[str, Value]] = None,
    ) -> SVG:
        """The picture `bondsim draw --view VIEW` draws: circuit, impedance, bondgraph or
        mechanical."""
        return SVG(self._native.draw(view, variant, _sets(set)))

    def __repr__(self) -> str:
        return f"<bondsim.Model {self.file!r}>"


def load(path: Union[str, os.PathLike]) -> Model:
    """Reads a model file (its imports are found beside it)."""
    return Model(_bondsim.NativeModel.load(os.fspath(path)))


def loads(text: str, dir: Optional[Union[str, os.PathLike]] = None) -> Model:
    """A model from its JSON text; `dir` is where its imports are found (default: the current
    folder)."""
    return Model(
        _bondsim.NativeModel.from_text(text, None if dir is None else os.fspath(dir), "<text>")
    )
