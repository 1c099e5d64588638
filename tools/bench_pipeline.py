"""Benchmark: the C++ line pipeline against the Python/OpenCV baseline on the same frames.

Both run single-threaded (cv2.setNumThreads(1) and the C++ core's OpenCV set to one thread) on the
same seeded synthetic frames in one run, each pass timing one pipeline over all frames and then the
next (order rotating between passes); per-frame wall time is taken from Python around each call.
The C++ pipeline is timed twice: its best code (AVX2 where the CPU has it) and its portable code
(CodePath.portable: what a CPU without AVX2 runs, SSE2 on x86-64, plain C++ elsewhere).
Two cache conditions, both reported:
- delivered (the headline keys): each frame is first copied (untimed) into a camera buffer, as the
  simulator's renderer or the camera driver has just written it when the robot loop processes it;
- cold: straight from the 500 pre-rendered frames (135 MB), so each call also waits on DRAM.
Prints a table and the verdict; with --json, one JSON object on the last line. Exits 0 (a
benchmark reports); with --check, a missed target exits 1.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable

import cv2
import numpy as np

from agv import _core
from agv.vision import CodePath, LinePipeline
from agv.vision import synthetic_frames as sf

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
import baseline_follow_line as baseline  # noqa: E402

TARGET_RATIO = 10.0
TARGET_PORTABLE_RATIO = 5.0
TARGET_CPP_US = 500.0
PIPELINES = ("cpp", "portable", "baseline")


def time_us(call: Callable[[np.ndarray], object], frame: np.ndarray) -> float:
    """Wall time of one call in microseconds."""
    start = time.perf_counter_ns()
    call(frame)
    return (time.perf_counter_ns() - start) / 1000.0


def measure(frames: list[np.ndarray], passes: int, delivered: bool) -> dict[str, np.ndarray]:
    """Per-call times of the pipelines: each pass runs one over all frames, then the next (the
    order rotating between passes), as each would run in its own robot loop."""
    best, portable = LinePipeline(), LinePipeline()
    portable.code_path = CodePath.portable
    calls: dict[str, Callable[[np.ndarray], object]] = {
        "cpp": best.process,
        "portable": portable.process,
        "baseline": baseline.follow_line,
    }
    for frame in frames[:20]:  # warm-up: caches, lazy set-up
        for call in calls.values():
            call(frame)
    camera_buffer = np.empty_like(frames[0])
    times: dict[str, list[float]] = {name: [] for name in calls}
    for p in range(passes):
        order = PIPELINES[p % 3 :] + PIPELINES[: p % 3]
        for name in order:
            call = calls[name]
            for frame in frames:
                if delivered:
                    np.copyto(camera_buffer, frame)
                times[name].append(time_us(call, camera_buffer if delivered else frame))
    return {name: np.asarray(t) for name, t in times.items()}


def summary(times: dict[str, np.ndarray]) -> dict[str, float]:
    """Median and p10/p90 of each, the ratio of the medians and the targets."""
    out: dict[str, float] = {}
    for name, t in times.items():
        out[f"{name}_us_median"] = float(np.median(t))
        out[f"{name}_us_p10"] = float(np.percentile(t, 10))
        out[f"{name}_us_p90"] = float(np.percentile(t, 90))
    out["ratio"] = out["baseline_us_median"] / out["cpp_us_median"]
    out["portable_ratio"] = out["baseline_us_median"] / out["portable_us_median"]
    return out


def centre_agreement_px(frames: list[sf.SyntheticFrame]) -> float:
    """Largest |baseline - C++| centre on the straight frames (baseline rows at the ROI's ends)."""
    pipeline = LinePipeline()
    aligned = baseline.BaselineParams(row_near_px=269, row_far_px=180)
    worst = 0.0
    for f in frames:
        if f.spec.kind is sf.FrameKind.straight:
            centre = baseline.follow_line(f.image, aligned).centre_px
            if centre is not None:
                worst = max(worst, abs(centre - pipeline.process(f.image).centroid_x_px))
    return worst


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line: frames, passes, seed, --json and --check."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=500)
    parser.add_argument("--passes", type=int, default=3, help="timed passes over the frames")
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--json", action="store_true", help="print one JSON object last")
    parser.add_argument(
        "--check", action="store_true", help="exit 1 when the target is missed (default: exit 0)"
    )
    return parser.parse_args(argv)


def run(args: argparse.Namespace) -> dict[str, float]:
    """Time both pipelines on delivered and cold frames; the summary with targets and verdict."""
    cv2.setNumThreads(1)
    _core.set_num_threads(1)
    synthetic = sf.frame_set(args.frames, seed=args.seed)
    frames = [f.image for f in synthetic]
    result = summary(measure(frames, args.passes, delivered=True))
    cold = summary(measure(frames, args.passes, delivered=False))
    result.update({f"cold_{key}": value for key, value in cold.items()})
    result.update(
        frames=args.frames,
        passes=args.passes,
        centre_agreement_px=centre_agreement_px(synthetic),
        target_ratio=TARGET_RATIO,
        target_portable_ratio=TARGET_PORTABLE_RATIO,
        target_cpp_us=TARGET_CPP_US,
        target_met=bool(
            result["ratio"] >= TARGET_RATIO
            and result["portable_ratio"] >= TARGET_PORTABLE_RATIO
            and result["cpp_us_median"] < TARGET_CPP_US
        ),
    )
    return result


def print_table(result: dict[str, float], frames: int, passes: int) -> None:
    """Print the timing table, the verdict on the target and the centre agreement."""
    print(f"line pipeline, {frames} synthetic 300x300 frames x {passes} passes, 1 thread")
    print(f"{'frames':<11}{'pipeline':<18}{'median us':>11}{'p10 us':>9}{'p90 us':>9}{'ratio':>8}")
    titles = (("cpp", "C++ best"), ("portable", "C++ portable"), ("baseline", "Python baseline"))
    for prefix, label in (("", "delivered"), ("cold_", "cold")):
        for name, title in titles:
            key = {"cpp": "ratio", "portable": "portable_ratio"}.get(name)
            ratio = f"{result[prefix + key]:.2f}x" if key else ""
            print(
                f"{label:<11}{title:<18}{result[f'{prefix}{name}_us_median']:>11.1f}"
                f"{result[f'{prefix}{name}_us_p10']:>9.1f}{result[f'{prefix}{name}_us_p90']:>9.1f}"
                f"{ratio:>8}"
            )
    print(
        f"target: ratio >= {TARGET_RATIO}x, portable_ratio >= {TARGET_PORTABLE_RATIO}x and "
        f"C++ < {TARGET_CPP_US:.0f} us (delivered frames): "
        f"{'met' if result['target_met'] else 'NOT met'}"
    )
    print(f"centre agreement on straight frames: max {result['centre_agreement_px']:.2f} px")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table (and JSON with --json); 0 unless --check and missed."""
    args = parse_args(argv)
    result = run(args)
    print_table(result, args.frames, args.passes)
    if args.json:
        print(json.dumps(result))
    return 1 if args.check and not result["target_met"] else 0


if __name__ == "__main__":
    sys.exit(main())
