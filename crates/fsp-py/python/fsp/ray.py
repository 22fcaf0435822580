"""Track many videos on a Ray cluster, with the outputs and resume behaviour of ``fsp batch``.

>>> import ray, fsp.ray                                          # doctest: +SKIP
>>> ray.init()                  # or ray.init(address="auto") on a cluster node   # doctest: +SKIP
>>> rows = fsp.ray.track_paths("clips.csv", "results/")          # doctest: +SKIP

Each video is one Ray task (``num_cpus`` CPUs each) running the same Rust code as ``fsp batch``:
it writes ``OUT/NAME.csv`` and ``OUT/NAME.json`` (NAME: the video's file stem, numbered when
shared), and ``OUT/summary.csv`` is rewritten after every finished video. Videos whose
``NAME.csv`` and ``NAME.json`` exist are skipped ("done earlier"), so an interrupted run resumes; a failing video
is a "failed" row and never stops the others.

On a cluster, every node needs this package (``pip install fsp-speech`` in the image, or a Ray
``runtime_env``) and must see the videos and ``OUT`` at the same paths (shared storage such as
NFS); pass absolute paths.

Ray itself is not a dependency of fsp: ``pip install "ray[default]"``.
"""

import os
import time

from . import _fsp

__all__ = ["track_paths"]


def _track(video, name, out, landmarks, subject, backend, repose, textures):
    # Runs in a Ray worker.
    from fsp import _fsp as native

    return native.batch_track(video, name, out, landmarks=landmarks, subject=subject,
                              backend=backend, repose=repose, textures=textures)


def track_paths(paths, out, *, landmarks=None, subjects=None, subject=None, backend="auto",
                repose=False, overwrite=False, num_cpus=1, progress=True, textures="single"):
    """Tracks every video of ``paths`` as Ray tasks; returns the summary rows (dicts with the
    columns of summary.csv), in input order.

    ``paths``: a list of video paths, or the path of a manifest (a CSV with a ``video`` column
    and optional ``landmarks``/``subject``/``speaker`` columns, or a folder of videos) as
    ``fsp batch`` reads it; the videos of one ``speaker`` share one subject (adapted here, before
    the tasks, into ``OUT/speakers/``), as with ``fsp batch``. ``landmarks`` / ``subjects``: per-video lists (None for none) for a list of
    paths. ``subject``: a subject file for every video without its own. ``repose``: re-pose
    and re-texture each video's subject on its first frame with a face, keeping the shape
    (``fsp batch --repose``). ``textures``: ``"single"`` or ``"auto"`` (``fsp batch
    --textures``: blended reference textures, two passes per video). ``overwrite``: track
    again videos whose results exist. Needs ``ray.init()`` first (it is called with defaults
    when Ray is not initialised).
    """
    import ray

    out = os.fspath(out)
    if isinstance(paths, (str, os.PathLike)) and (landmarks is not None or subjects is not None):
        raise ValueError("landmarks and subjects come from the manifest when paths is one")
    if isinstance(paths, (str, os.PathLike)):
        items = _fsp.batch_manifest(os.fspath(paths), out, overwrite)  # adapts its speakers
    else:
        items = _fsp.batch_items([os.fspath(p) for p in paths], landmarks, subjects)
    os.makedirs(out, exist_ok=True)
    if textures not in ("single", "auto"):
        raise ValueError(f'textures must be "single" or "auto" for a batch, got {textures!r}')
    if not ray.is_initialized():
        ray.init()
    task = ray.remote(num_cpus=num_cpus)(_track)
    subject = os.fspath(subject) if subject is not None else None
    rows = [None] * len(items)
    pending = {}
    for i, (video, lm, subj, name, own_repose) in enumerate(items):
        earlier = None if overwrite else _fsp.batch_earlier(video, name, out)
        if earlier is not None:
            rows[i] = earlier
            continue
        ref = task.remote(video, name, out, lm, subj if subj is not None else subject, backend,
                          repose or own_repose, textures)
        pending[ref] = i
    _fsp.batch_write_summary(out, [r for r in rows if r is not None])
    t0, total, finished = time.time(), len(pending), 0
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            i = pending.pop(ref)
            rows[i] = ray.get(ref)
            finished += 1
            _fsp.batch_write_summary(out, [r for r in rows if r is not None])
            if progress:
                print(f"fsp.ray: {finished}/{total} videos, {time.time() - t0:.0f} s"
                      f" ({items[i][0]}: {rows[i]['status']})", flush=True)
    return rows
