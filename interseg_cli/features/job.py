"""`interseg extract-features`: features at the max-degree and target vertices of every action.

One task per recording (:func:`extract_recording`), run by :func:`extract_all` on an
:class:`~interseg_cli.executor.Executor` (this process, a process pool or Ray); the command merges
the rows with an existing output (resume), sorts them and writes the Parquet table atomically. Loading and perception are injectable so tests can drive the job.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from interseg_cli.executor import Executor, TaskFailure, TaskReport, run_tasks
from interseg_cli.features.config import FeatureConfig, feature_config_hash
from interseg_cli.features.errors import FeatureError
from interseg_cli.features.groundtruth import outcome_columns
from interseg_cli.features.table import TableMeta
from interseg_cli.features.textons import TextonCodebook
from interseg_cli.features.vector import FeatureExtractor
from interseg_cli.io.errors import MissingTopicError
from interseg_cli.io.sync import SyncConfig
from interseg_cli.io.truncation import TruncationWarning
from interseg_cli.io.types import ActionEvent, Episode, Observation
from interseg_cli.jsonsafe import jsonable
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.errors import PerceptionError
from interseg_cli.perception.types import PerceivedScene, SceneGraph

Loader = Callable[..., Episode]
Perceiver = Callable[..., PerceivedScene]


def _default_loader(
    path: str,
    recover: bool = False,
    profile: str | None = None,
    sync: SyncConfig | None = None,
    verify: bool = True,
) -> Episode:
    """io's load_episode with the run's topic profile (name or path) and ``[sync]`` table."""
    from interseg_cli.io.episode import load_episode
    from interseg_cli.io.profile import load_profile

    return load_episode(
        path, profile=load_profile(profile), sync=sync or SyncConfig(), recover=recover, verify=verify
    )


def _default_perceiver(obs: Observation, config: PerceptionConfig | None = None) -> PerceivedScene:
    from interseg_cli.perception.pipeline import perceive

    return perceive(obs, config)


@dataclass(frozen=True)
class JobSettings:
    """Everything a worker needs (picklable): configs, codebook and the injectable stages."""

    features: FeatureConfig
    codebook: TextonCodebook
    perception: PerceptionConfig | None = None  # None: its defaults
    recover: bool = False
    verify: bool = True  # check the recordings' CRCs (MCAP)
    profile: str | None = None  # topic profile (name or path); None = the default profile
    sync: SyncConfig = field(default_factory=SyncConfig)
    loader: Loader | None = None  # None: interseg_cli.io.episode.load_episode
    perceiver: Perceiver | None = None  # None: interseg_cli.perception.pipeline.perceive


@dataclass
class RecordingResult:
    """Rows of one recording, or why it was skipped, plus per-event notes."""

    recording: str
    rows: list[dict[str, Any]] = field(default_factory=list)
    skipped: str | None = None
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)  # e.g. "reading a truncated recording"


def nearest_graph(graphs: Sequence[SceneGraph], point: np.ndarray) -> tuple[int, int] | None:
    """(graph index, vertex position) of the vertex centroid nearest ``point`` (3,) over all graphs."""
    best, best_d = None, np.inf
    for gi, g in enumerate(graphs):
        if not g.vertices:
            continue
        c = np.array([v.centroid for v in g.vertices], dtype=np.float64)
        d = np.linalg.norm(c - point, axis=1)
        j = int(np.argmin(d))
        if d[j] < best_d:
            best, best_d = (gi, j), float(d[j])
    return best


def spectral_norm_after(before: SceneGraph, after: Sequence[SceneGraph], margin: float) -> float:
    """Spectral norm of the graphs observed after the action in the region of ``before``: those
    with a vertex centroid within ``margin`` of one of ``before``'s. Their joint adjacency is block
    diagonal, so its spectral norm is the largest of theirs (0 when none remain)."""
    if not before.vertices:
        return 0.0
    c0 = np.array([v.centroid for v in before.vertices], dtype=np.float64)
    best = 0.0
    for g in after:
        if not g.vertices:
            continue
        c1 = np.array([v.centroid for v in g.vertices], dtype=np.float64)
        d = np.linalg.norm(c1[:, None, :] - c0[None, :, :], axis=2)
        if (d <= margin).any():
            best = max(best, g.spectral_norm())
    return best


def _pixel_of(scene: PerceivedScene, point: np.ndarray) -> tuple[int, int] | None:
    T = np.linalg.inv(np.asarray(scene.base_T_camera, dtype=np.float64))
    p = T[:3, :3] @ point + T[:3, 3]
    if p[2] <= 0:
        return None
    K = np.asarray(scene.K, dtype=np.float64)
    return int(np.floor(K[0, 0] * p[0] / p[2] + K[0, 2])), int(np.floor(K[1, 1] * p[1] / p[2] + K[1, 2]))


class _Scenes:
    """Perceive each observation at most once (a few kept: consecutive events share views)."""

    def __init__(self, settings: JobSettings, size: int = 3) -> None:
        self.settings = settings
        self.cache: OrderedDict[int, PerceivedScene] = OrderedDict()
        self.size = size

    def get(self, obs: Observation) -> PerceivedScene:
        key = id(obs)
        if key not in self.cache:
            self.cache[key] = (self.settings.perceiver or _default_perceiver)(obs, self.settings.perception)
            while len(self.cache) > self.size:
                self.cache.popitem(last=False)
        return self.cache[key]


def event_row(
    recording: str, episode: Episode, event: ActionEvent, scenes: _Scenes, fx: FeatureExtractor
) -> dict[str, Any] | str:
    """The table row of one action, or a string saying why it has none."""
    before = episode.observation_before(event)
    if before is None:
        return f"step {event.step}: no observation before the action"
    try:
        scene = scenes.get(before)
    except PerceptionError as err:
        return f"step {event.step}: perception failed: {err}"
    target = np.asarray(event.target, dtype=np.float64).reshape(3)
    found = nearest_graph(scene.graphs, target)
    if found is None:
        return f"step {event.step}: no object cluster in the view before the action"
    gi, tpos = found
    graph = scene.graphs[gi]
    mpos = graph.max_degree_vertex()
    f_max, src_max = fx.at_with_source(scene, graph, mpos)
    f_tgt, src_tgt = (f_max, src_max) if tpos == mpos else fx.at_with_source(scene, graph, tpos)
    after = episode.observation_after(event)
    norm_after, clusters_after = None, None
    if after is not None:
        try:
            s_after = scenes.get(after)
            norm_after = spectral_norm_after(graph, s_after.graphs, fx.config.after_region_margin)
            clusters_after = len(s_after.graphs)
        except PerceptionError:
            pass
    row: dict[str, Any] = {
        "recording": recording,
        "episode": int(event.episode),
        "step": int(event.step),
        "stamp_ns": int(event.stamp_ns),
        "end_stamp_ns": int(event.end_stamp_ns),
        "obs_stamp_ns": int(before.stamp_ns),
        "after_stamp_ns": None if after is None else int(after.stamp_ns),
        "primitive": event.primitive,
        "policy": event.policy,
        "recorded_label": int(event.label),
        "action_success": bool(event.success),
        "target_x": float(target[0]),
        "target_y": float(target[1]),
        "target_z": float(target[2]),
        "cluster": int(graph.cluster),
        "maxdeg_vertex": int(graph.vertices[mpos].id),
        "target_vertex": int(graph.vertices[tpos].id),
        "features": f_max,
        "target_features": f_tgt,
        "colour_source": src_max,
        "target_colour_source": src_tgt,
        "graph_vertices": len(graph.vertices),
        "graph_edges": int(len(graph.edges)),
        "spectral_norm_before": graph.spectral_norm(),
        "spectral_norm_after": norm_after,
        "clusters_before": len(scene.graphs),
        "clusters_after": clusters_after,
    }
    row.update(outcome_columns(episode, event, before, after, _pixel_of(scene, target)))
    return row


def _load(path: str, settings: JobSettings) -> Episode:
    if settings.loader is not None:
        return settings.loader(path, recover=settings.recover)
    return _default_loader(
        path, recover=settings.recover, profile=settings.profile, sync=settings.sync, verify=settings.verify
    )


def extract_recording(path: str, settings: JobSettings) -> RecordingResult:
    """Rows of every ActionEvent of one recording (worker entry point).

    A missing stream or a recording without actions is a skip; other recording errors propagate.
    """
    import warnings

    res = RecordingResult(path)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", TruncationWarning)
            episode = _load(path, settings)
        res.warnings = [str(w.message) for w in caught if issubclass(w.category, TruncationWarning)]
    except MissingTopicError as err:
        msg = str(err)
        res.skipped = f"missing stream: {msg[len(path) + 2 :] if msg.startswith(path + ': ') else msg}"
        return res
    if not episode.actions:
        res.skipped = "no ActionEvents"
        return res
    fx = FeatureExtractor(settings.features, settings.codebook)
    scenes = _Scenes(settings)
    for event in episode.actions:
        out = event_row(path, episode, event, scenes, fx)
        if isinstance(out, str):
            res.notes.append(out)
        else:
            res.rows.append(out)
    return res


def job_meta(settings: JobSettings, provenance: dict[str, Any] | None = None) -> TableMeta:
    """Schema metadata: layout, the perception and features configs, their hash
    (:func:`feature_config_hash`, the table's ``config_hash``) and ``provenance`` (the run's
    whole pipeline config and its hash)."""
    perception = settings.perception if settings.perception is not None else PerceptionConfig()
    cfg: dict[str, Any] = {
        "features": dataclasses.asdict(settings.features),
        "perception": dataclasses.asdict(perception),
    }
    if provenance:
        cfg.update(provenance)
    cfg = jsonable(cfg)
    book = settings.codebook
    return TableMeta(
        layout=settings.features.layout,
        config=cfg,
        config_hash=feature_config_hash(perception, settings.features),
        textons={"id": book.id, "k": book.k, "fitted_on": book.fitted_on},
    )


def _extract_task(task: tuple[str, JobSettings]) -> RecordingResult:
    """Executor task: one recording (module level, so it pickles)."""
    path, settings = task
    return extract_recording(path, settings)


def extract_all(
    paths: Sequence[str],
    settings: JobSettings,
    executor: Executor,
    on_done: Callable[[RecordingResult], None] | None = None,
) -> tuple[list[RecordingResult], list[TaskFailure]]:
    """Extract every recording on ``executor`` (one task per recording, each retried once);
    returns the results of the recordings that succeeded, in ``paths`` order whatever order the
    tasks finished in, and the failures by recording path."""
    report = run_tasks(
        _extract_task,
        [(p, settings) for p in paths],
        names=list(paths),
        executor=executor,
        on_done=None if on_done is None else (lambda i, r: on_done(r)),
    )
    return [report.results[i] for i in range(len(paths)) if i in report.results], report.failures


def run_pool(
    paths: Sequence[str],
    settings: JobSettings,
    jobs: int,
    on_done: Callable[[RecordingResult], None] | None = None,
) -> list[RecordingResult]:
    """Extract every recording on a local process pool (``jobs`` spawned workers; 1 = in this
    process), in ``paths`` order; a recording that fails twice raises FeatureError naming it."""
    results, failures = extract_all(paths, settings, Executor("process", max(1, jobs)), on_done)
    if failures:
        raise FeatureError(TaskReport(failures=failures).failure_summary("recording"))
    return results


def fit_codebook_from_recordings(
    paths: Sequence[str], settings: JobSettings, *, frames: int = 24, seed: int = 0
) -> TextonCodebook:
    """Fit a texton codebook on up to ``frames`` views (those before actions, evenly spread over
    the recordings; seeded), restricted to object-cluster pixels as perception finds them."""
    views: list[np.ndarray] = []
    masks: list[np.ndarray] = []
    candidates: list[tuple[str, Observation]] = []
    for p in paths:
        try:
            ep = _load(p, settings)
        except MissingTopicError:
            continue
        seen: set[int] = set()
        for ev in ep.actions:
            o = ep.observation_before(ev)
            if o is not None and id(o) not in seen:
                seen.add(id(o))
                candidates.append((p, o))
    if not candidates:
        raise FeatureError("--fit-textons: no observation before an action in the given recordings")
    rng = np.random.default_rng(seed)
    pick = sorted(rng.choice(len(candidates), min(frames, len(candidates)), replace=False).tolist())
    for i in pick:
        obs = candidates[i][1]
        try:
            scene = (settings.perceiver or _default_perceiver)(obs, settings.perception)
            mask = np.asarray(scene.cluster_labels) >= 0
        except PerceptionError:
            continue
        if mask.sum() >= settings.features.texton_k:
            views.append(obs.rgb)
            masks.append(mask)
    if not views:
        raise FeatureError("--fit-textons: perception found no object pixels in the sampled views")
    from interseg_cli.features.textons import GaborBank

    cfg = settings.features
    bank = GaborBank(
        cfg.gabor_orientations,
        cfg.gabor_scales,
        cfg.gabor_ksize,
        cfg.gabor_sigma,
        cfg.gabor_lambda,
        cfg.gabor_gamma,
    )
    return TextonCodebook.fit(
        views,
        k=cfg.texton_k,
        seed=seed,
        masks=masks,
        bank=bank,
        fitted_on=f"{len(views)} view(s) of {len(paths)} recording(s), seed {seed}",
    )
