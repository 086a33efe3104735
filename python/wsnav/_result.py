"""What :func:`wsnav.run` returns: :class:`Result`, one filter's estimates as numpy arrays,
with the run's other filters beside it; :class:`ErrorSeries`."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Dict, Iterator, List, Literal, Mapping, NamedTuple, Optional, Tuple

import numpy as np

from . import _wsnav
from ._drive import BoolArray, FilterName, FloatArray, IntArray, PathLike

if TYPE_CHECKING:
    import pandas as pd

class Verdict(NamedTuple):
    """Which filter to use on this drive, and why: ``filter`` (None when nothing tells the
    filters apart: no outage and no truth), ``text`` (one sentence backed by the numbers, as the
    CLI prints it after ``verdict:``) and ``scores`` (each filter's figure, lower is better: the
    position error at the outage's end, m, against the run's reference; without an outage, the
    RMS error against truth while GNSS was used). The fused filter is kept unless another beats
    it by more than 10 %. ``str(verdict)`` is the sentence."""

    filter: Optional[str]
    text: str
    scores: Dict[str, float]

    def __str__(self) -> str:
        return self.text

    def __repr__(self) -> str:
        return f"Verdict({self.text!r})"


class ErrorSeries(NamedTuple):
    """Errors against the reference at each reference sample inside the outage."""

    stamp_ns: IntArray
    position_m: FloatArray
    heading_rad: FloatArray

    def __repr__(self) -> str:
        n = len(self.stamp_ns)
        if n == 0:
            return "ErrorSeries(0 samples)"
        span = (int(self.stamp_ns[-1]) - int(self.stamp_ns[0])) * 1e-9
        finite = self.position_m[np.isfinite(self.position_m)]
        peak = f", peak {float(finite.max()):.3f} m, last {float(self.position_m[-1]):.3f} m" if finite.size else ""
        return f"ErrorSeries({n} samples over {span:.1f} s{peak})"

    def to_pandas(self, index: Optional[Literal["datetime"]] = "datetime") -> "pd.DataFrame":
        """The errors as a DataFrame: ``stamp_ns``, ``t_s`` (seconds since the first error
        sample), ``position_m``, ``heading_rad``; ``index="datetime"`` (default) a UTC
        ``DatetimeIndex`` named ``time``, ``None`` a ``RangeIndex``. Needs pandas."""
        from ._pandas import frame

        return frame(
            {"stamp_ns": self.stamp_ns, "position_m": self.position_m, "heading_rad": self.heading_rad},
            self.stamp_ns, index, "ErrorSeries.to_pandas()",
        )


class Result:
    """What :func:`run` returns: estimates at the output rate as numpy arrays.

    Columns (one row per estimate): ``stamp_ns`` (a wheel-sample stamp, as the CLI's), ``lat_deg``,
    ``lon_deg``, ``east_m``, ``north_m``, ``yaw_rad``, ``speed_mps``, ``yaw_rate_radps``,
    ``radius_left_m``, ``radius_right_m``, ``gyro_scale``, ``gyro_bias_radps`` (NaN for filters
    without a gyro), ``gnss_used`` (bool), ``state`` and ``covariance_diagonal`` (n x k, in
    ``state_names`` order). ``state_names`` is the core's state vector in the paper's order
    (eq. 38: ``east_m, north_m, yaw_rad, radius_right_m, radius_left_m[, inv_gyro_scale,
    gyro_bias_over_scale_radps]``): right radius before left, unlike the columns
    ``radius_left_m, radius_right_m``. It stays so because ``state``, ``covariance_diagonal``,
    the streaming filters' ``state`` and ``covariance`` and the CLI CSV's ``var_*`` columns all
    follow it; take a state by name (``r.state[:, r.state_names.index("radius_left_m")]``, or
    :meth:`to_pandas`'s named columns), not by position. Also ``metrics`` (the paper's outage table, or None), ``stats``
    (filter counters, GNSS withheld, measurements refused: in all, ``refused_by_kind`` with the
    count, first stamp and first error of each kind, and apart from those the fixes at Null
    Island, ``null_island`` and ``null_island_first_stamp_ns``), ``errors`` (an
    :class:`ErrorSeries`), ``calibration`` (``{"pre_outage": ..., "post_outage": ..., "final": ...}``: the
    radii and gyro calibration with covariances and 1-sigmas when the outage began, when it
    ended (None when the drive ends inside it) and at the end of the drive (the
    gyro's ``scale_sigma`` and ``bias_sigma_radps`` to first order from the covariance of its
    states ``[1/a, b/a]``, which ``state_covariance`` holds), each a
    dict that ``run(calibration=...)`` takes back, or None), ``origin`` (the filter's ENU origin
    lat, lon, alt at the end: its frame moves with the car on long drives), ``output_origin`` (the
    origin of the ``east_m`` / ``north_m`` columns: the configured origin or the first fix; the
    CSV's origin line), ``reference`` (``"truth"`` or ``"gnss"``: what ``metrics`` and ``errors``
    are against) and ``loop_s`` (time of the Rust loop, s). Export with :meth:`to_csv`,
    :meth:`to_geojson`, :meth:`to_kml`.

    With ``run(..., smooth=True)`` the columns are the fixed-interval smoothed estimates (speed
    and yaw rate stay the forward pass's) and ``forward`` is a :class:`Result` with the forward
    pass's columns (the rest shared); else ``forward`` is None. With ``run(..., events=True)``,
    ``events`` is the list of tyre events, dicts with the keys of the CLI's ``run --events``
    lines (``stamp_ns``, ``kind``, ``wheel``, ``radius_change_m``, ``sigma_m``,
    ``baseline_radius_m``, ``filter``; None for unknowns), and :meth:`events_to_pandas` a
    DataFrame of them; without it ``events`` is empty.
    """

    stamp_ns: IntArray
    lat_deg: FloatArray
    lon_deg: FloatArray
    east_m: FloatArray
    north_m: FloatArray
    yaw_rad: FloatArray
    speed_mps: FloatArray
    yaw_rate_radps: FloatArray
    radius_left_m: FloatArray
    radius_right_m: FloatArray
    gyro_scale: FloatArray
    gyro_bias_radps: FloatArray
    gnss_used: BoolArray
    state: FloatArray
    covariance_diagonal: FloatArray
    state_names: List[str]
    filter: FilterName
    metrics: Optional[Dict[str, float]]
    stats: Dict[str, Any]
    errors: ErrorSeries
    calibration: Dict[str, Optional[Dict[str, Any]]]
    origin: Optional[Tuple[float, float, float]]
    output_origin: Optional[Tuple[float, float, float]]
    reference: Literal["truth", "gnss"]
    outage_ns: Optional[Tuple[int, int]]
    config: Dict[str, Any]
    loop_s: float
    forward: Optional["Result"]
    events: List[Dict[str, Any]]
    tyre_monitor: Optional[Dict[str, Any]]

    _COLUMNS = (
        "stamp_ns", "lat_deg", "lon_deg", "east_m", "north_m", "yaw_rad", "speed_mps", "yaw_rate_radps",
        "radius_left_m", "radius_right_m", "gyro_scale", "gyro_bias_radps", "gnss_used",
    )

    def __init__(self, out: Mapping[str, Any], run: Optional[Mapping[str, Any]] = None) -> None:
        for k in self._COLUMNS + ("state", "covariance_diagonal"):
            setattr(self, k, out[k])
        self._extra = {k: out.get(k) for k in ("alt_m", "sigma_east_north_m", "sigma_yaw_rad", "nis")}
        self.state_names = list(out["state_names"])
        self.filter = out["filter"]
        self.metrics = out["metrics"]
        self.stats = out["stats"]
        e = out["errors"]
        self.errors = ErrorSeries(e["stamp_ns"], e["position_m"], e["heading_rad"])
        self.calibration = out["calibration"]
        self.origin = out["origin"]
        self.outage_ns = out["outage_ns"]
        self.loop_s = float(out.get("loop_s", 0.0))
        # The ENU origin of east_m / north_m (the CSV's origin line): the first output's frame.
        self.output_origin = out.get("output_origin", self.origin)
        # What the outage metrics and errors are against (run() sets it from its `reference`).
        self.reference = "truth" if out.get("reference") == "truth" else "gnss"
        # The configuration the run used (run() sets it: drive.config with run's config over it).
        self.config = dict(out.get("config") or {})
        self.events = list(out.get("events") or [])
        #: With ``tyre_events=True``: the tyre monitor at the end of the drive,
        #: ``{"state": "learning", "since_ns": None}`` while it still learns its baseline (3-6
        #: minutes of driving with GNSS; nothing can be reported before) or ``{"state":
        #: "watching", "since_ns": stamp}`` once it watches; ``None`` without the monitor.
        self.tyre_monitor: Optional[Dict[str, Any]] = out.get("tyre_monitor")
        forward = out.get("forward")
        if forward is not None:
            self.forward = Result({**out, **forward, "forward": None})
        else:
            self.forward = None
        run = run or {}
        #: The run's warnings (the CLI's ``warning:`` lines), also warned as :class:`WsnavWarning`.
        self.warnings: List[str] = list(run.get("warnings") or [])
        #: The run's summary, as ``wsnav-cli run`` prints it on stdout.
        self.summary: str = str(run.get("summary") or "")
        #: Every filter of the run by name, in output order (this one among them).
        self.results: Dict[str, "Result"] = {self.filter: self}
        verdict: Tuple[Optional[str], str, Dict[str, float]] = run.get("verdict") or (None, "", {})
        #: Which filter of the run to use, and why (:class:`Verdict`); the same for every
        #: filter's result of one run.
        self.verdict = Verdict(verdict[0], str(verdict[1]), dict(verdict[2]))
        #: With ``run(..., report=DIR, sweep_s=[...])``: the outage sweep (a ``SweepResult``).
        self.sweep: Any = None

    @property
    def smoothed(self) -> bool:
        """True when the columns are smoothed (``run(..., smooth=True)``)."""
        return self.forward is not None

    def events_to_pandas(self, index: Optional[Literal["datetime"]] = "datetime") -> Any:
        """The tyre events as a pandas DataFrame, one row per event, the columns of
        :attr:`events` (empty, with those columns, when there were none), indexed as every other
        frame: ``index="datetime"`` (default) a UTC ``DatetimeIndex`` named ``time`` from
        ``stamp_ns`` (and a ``t_s`` column after it), ``None`` a ``RangeIndex``. Needs pandas
        (``pip install pandas``)."""
        from ._pandas import frame

        columns = ["stamp_ns", "kind", "wheel", "radius_change_m", "sigma_m", "baseline_radius_m", "filter"]
        data: Dict[str, Any] = {c: [e.get(c) for e in self.events] for c in columns}
        data["stamp_ns"] = np.asarray(data["stamp_ns"], dtype=np.int64)
        for c in ("radius_change_m", "sigma_m", "baseline_radius_m"):
            data[c] = np.asarray([np.nan if v is None else v for v in data[c]], dtype=float)
        return frame(data, data["stamp_ns"], index, "Result.events_to_pandas()")

    def __len__(self) -> int:
        return len(self.stamp_ns)

    def __getitem__(self, filter: str) -> "Result":
        """The result of another filter of the same run (``r["gyro"]``)."""
        try:
            return self.results[filter]
        except KeyError:
            raise KeyError(f"{filter!r}: the run's filters are {list(self.results)}") from None

    @property
    def filters(self) -> Tuple[str, ...]:
        """The run's filters, in output order (``self.filter`` is the first)."""
        return tuple(self.results)

    def _csv_columns(self) -> Dict[str, Any]:
        d: Dict[str, Any] = {k: getattr(self, k) for k in self._COLUMNS + ("state", "covariance_diagonal")}
        d.update({k: v for k, v in self._extra.items() if v is not None})
        d["filter"] = self.filter
        d["output_origin"] = self.output_origin
        d["forward"] = None if self.forward is None else self.forward._csv_columns()
        return d

    def __repr__(self) -> str:
        m = "" if self.metrics is None else f", outage error {self.metrics['position_error_m']:.3f} m"
        v = "" if self.verdict.filter is None else f"; the run's verdict: use {self.verdict.filter}"
        return f"Result({self.filter}: {len(self)} estimates{m}{v})"

    def to_csv(self, path: PathLike, *, filters: Optional[List[str]] = None) -> None:
        """Write the estimates in exactly the CLI's CSV format: the CSV ``wsnav-cli run --csv``
        writes for the same run, byte for byte (every filter of the run, in its order of rows,
        with a ``filter`` column when there are several; ``filters`` names a subset). See
        :func:`wsnav.export.to_csv`."""
        from . import export

        export.to_csv(self, path, filters=filters)

    def to_parquet(self, path: PathLike, *, filters: Optional[List[str]] = None) -> None:
        """Write the estimates as ``wsnav-cli run --parquet`` does: the CSV's columns in its order
        and rows, typed (``stamp_ns`` int64, ``time_utc`` timestamp[ns, UTC], ``gnss_used``
        bool, ``filter`` string, the rest float64, empty cells null). Needs pyarrow
        (``pip install ".[pandas]"``). See :func:`wsnav.export.to_parquet`."""
        from . import export

        export.to_parquet(self, path, filters=filters)

    def to_geojson(self, path: PathLike) -> Dict[str, Any]:
        """Write (and return) a GeoJSON FeatureCollection: the track as a LineString, the GNSS
        outage as its own LineString feature. See :func:`wsnav.export.to_geojson`."""
        from . import export

        return export.to_geojson(self, path)

    def to_kml(self, path: PathLike) -> None:
        """Write a KML 2.2 document: the track and the GNSS outage as two placemarks. See
        :func:`wsnav.export.to_kml`."""
        from . import export

        export.to_kml(self, path)

    @property
    def track_m(self) -> Optional[FloatArray]:
        """The effective rear track (m) at each estimate, for the filters that learn it
        (``fused``, ``wheelspeed``); None for the others (their track is the config's)."""
        if "track_m" not in self.state_names:
            return None
        return np.asarray(self.state[:, self.state_names.index("track_m")])

    @property
    def track_sigma_m(self) -> Optional[FloatArray]:
        """The 1-sigma of :attr:`track_m` (m); None where the filter does not learn it."""
        if "track_m" not in self.state_names:
            return None
        return np.sqrt(np.maximum(self.covariance_diagonal[:, self.state_names.index("track_m")], 0.0))

    def to_pandas(self, index: Optional[Literal["datetime"]] = "datetime") -> "pd.DataFrame":
        """The estimates as a pandas DataFrame. Needs pandas (``pip install pandas``).

        ``index="datetime"`` (default): a UTC ``DatetimeIndex`` named ``time`` from
        ``stamp_ns``; ``index=None``: a ``RangeIndex``. Columns: ``stamp_ns``, ``t_s`` (seconds
        since the first estimate), the result's columns (``lat_deg`` ... ``gnss_used``), then the
        states that are not already a column as ``state_<name>`` (``state_radius_m``,
        ``state_inv_gyro_scale``, ...: ``east_m``, ``yaw_rad``, ``radius_left_m``, ... are there
        once, under their own names), and the covariance diagonal as ``var_<name>`` for every
        state. ``attrs``: ``filter``, ``origin`` and ``output_origin`` (``(lat, lon, alt)``: the
        filter's ENU origin and that of ``east_m``/``north_m``), ``config`` (the run's
        configuration), ``metrics`` (or None), ``reference`` (``"truth"`` or ``"gnss"``),
        ``outage_ns`` and ``smoothed``.
        """
        from ._pandas import frame

        data: Dict[str, Any] = {k: getattr(self, k) for k in self._COLUMNS}
        for i, name in enumerate(self.state_names):
            if name not in data:
                data[f"state_{name}"] = self.state[:, i]
        for i, name in enumerate(self.state_names):
            data[f"var_{name}"] = self.covariance_diagonal[:, i]
        df = frame(data, self.stamp_ns, index, "Result.to_pandas()")
        df.attrs.update(
            filter=self.filter, origin=self.origin, output_origin=self.output_origin, config=self.config,
            metrics=None if self.metrics is None else dict(self.metrics), reference=self.reference,
            outage_ns=self.outage_ns, smoothed=self.smoothed,
        )
        return df


