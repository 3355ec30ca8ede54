"""VN-DGCNN patch encoder on a CPU: the literal formulation versus the fast one.

Run: .venv/bin/python benchmarks/bench_encoder.py [--configs fast,paper,descriptor] [--threads 2]
     [--repeats 3] [--patches 32] [--pairs 16] [--compile]

For each encoder config it builds the fast :class:`PatchEncoder` and the literal
:class:`LiteralPatchEncoder` with the same weights and times, interleaved
(literal, fast, literal, fast, ...; best of ``--repeats``):

* inference: eval mode, no grad, ``--patches`` patches of 512 points per call;
* training: one NT-Xent step (forward, backward, Adam) over ``--pairs`` view pairs.

It prints patches/s and pairs/s (wall clock, best run) and the CPU time of the best
run, which is less sensitive to other processes on a shared machine; then the
largest output difference between the formulations (eval and train mode, float32
and float64) and the largest gradient difference. ``--compile`` adds a
``torch.compile`` row for the fast formulation (compile time excluded, reported).

``descriptor`` (in ``--configs``) times the learned metric on the hand-crafted
descriptor (:class:`partsym.nn.descriptor_head.DescriptorHead`, the faster
equivalent the real-mesh set prefers, docs/training.md) against the fast VN-DGCNN
in the same run, interleaved, on the same patches: inference and one NT-Xent
training step, with their ratio.
"""

from __future__ import annotations

import argparse
import copy
import os
import time
from collections.abc import Callable

import numpy as np
import torch
import torch.nn.functional as F

from partsym.constants import PATCH_POINTS
from partsym.nn.descriptor_head import DescriptorHead
from partsym.nn.encoder import EncoderConfig, PatchEncoder
from partsym.nn.literal import LiteralPatchEncoder

CONFIGS = {"fast": EncoderConfig, "paper": EncoderConfig.paper}


def surface_patches(count: int, n_points: int, rng: np.random.Generator) -> np.ndarray:
    """Random quadric surface patches, randomly posed: ``(count, n_points, 3)`` float32.

    Points on a 2-manifold give kNN graphs like those of real geodesic patches.
    """
    uv = rng.uniform(-1.0, 1.0, size=(count, n_points, 2))
    curvature = rng.normal(scale=0.6, size=(count, 1, 3))
    height = (
        curvature[..., 0] * uv[..., 0] ** 2
        + curvature[..., 1] * uv[..., 1] ** 2
        + curvature[..., 2] * uv[..., 0] * uv[..., 1]
    )
    points = np.concatenate([uv, height[..., None]], axis=-1)
    rotations = np.linalg.qr(rng.normal(size=(count, 3, 3)))[0]
    points = points @ rotations + rng.normal(size=(count, 1, 3))
    return points.astype(np.float32)


def nt_xent(z: torch.Tensor, temperature: float = 0.1) -> torch.Tensor:
    """NT-Xent over ``z : (2P, d)``, rows ``i`` and ``i + P`` being the two views of a pair."""
    z = F.normalize(z, dim=1)
    n_pairs = z.shape[0] // 2
    similarity = (z @ z.T) / temperature
    similarity = similarity.masked_fill(
        torch.eye(2 * n_pairs, dtype=torch.bool, device=z.device), float("-inf")
    )
    positives = torch.cat([torch.arange(n_pairs, 2 * n_pairs), torch.arange(n_pairs)])
    return F.cross_entropy(similarity, positives.to(z.device))


def best_of(
    functions: dict[str, Callable[[], object]], repeats: int
) -> dict[str, tuple[float, float]]:
    """Run each function ``repeats`` times, interleaved; best (wall, cpu) seconds per name."""
    best = {name: (np.inf, np.inf) for name in functions}
    for _ in range(repeats):
        for name, function in functions.items():
            wall, cpu = time.perf_counter(), time.process_time()
            function()
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
            if wall < best[name][0]:
                best[name] = (wall, cpu)
    return best


def max_difference(
    config: EncoderConfig, patches: np.ndarray, dtype: torch.dtype
) -> dict[str, float]:
    """Largest |fast - literal| of outputs (eval, train) and of parameter gradients (train)."""
    torch.manual_seed(0)
    fast = PatchEncoder(config).to(dtype)
    x = torch.as_tensor(patches).to(dtype)
    with torch.no_grad():  # non-trivial running statistics for the eval-mode comparison
        for _ in range(3):
            fast(x)
    literal = LiteralPatchEncoder(config).to(dtype)
    literal.load_state_dict(fast.state_dict())
    result = {}
    with torch.no_grad():
        fast.eval()
        literal.eval()
        result["eval"] = (fast(x) - literal(x)).abs().max().item()
    fast.train()
    literal.train()
    outputs = []
    for model in (fast, literal):
        z = model(x)
        nt_xent(z).backward()
        outputs.append(z.detach())
    result["train"] = (outputs[0] - outputs[1]).abs().max().item()
    result["grad"] = max(
        (a.grad - b.grad).abs().max().item()
        for a, b in zip(fast.parameters(), literal.parameters(), strict=True)
    )
    result["grad_scale"] = max(b.grad.abs().max().item() for b in literal.parameters())
    return result


def inference_call(model: torch.nn.Module, patches: torch.Tensor) -> Callable[[], None]:
    """One eval-mode, no-grad forward pass over ``patches``, as a timed function."""

    def run() -> None:
        model.eval()
        with torch.no_grad():
            model(patches)

    return run


def training_step(model: torch.nn.Module, views: torch.Tensor) -> Callable[[], None]:
    """One NT-Xent step (forward, backward, Adam) over ``views``, as a timed function."""
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)

    def step() -> None:
        model.train()
        optimizer.zero_grad()
        nt_xent(model(views)).backward()
        optimizer.step()

    return step


def bench_config(name: str, args: argparse.Namespace, rng: np.random.Generator) -> None:
    config = CONFIGS[name]()
    torch.manual_seed(0)
    fast = PatchEncoder(config)
    literal = LiteralPatchEncoder(config)
    literal.load_state_dict(fast.state_dict())
    models: dict[str, torch.nn.Module] = {"literal": literal, "fast": fast}
    compile_seconds = {}
    patches = torch.as_tensor(surface_patches(args.patches, PATCH_POINTS, rng))
    views = torch.as_tensor(surface_patches(2 * args.pairs, PATCH_POINTS, rng))
    if args.compile:
        for mode, example in (("eval", patches), ("train", views)):
            compiled_model = copy.deepcopy(fast)
            compiled_model.train(mode == "train")
            start = time.perf_counter()
            compiled = torch.compile(compiled_model, dynamic=False)
            if mode == "eval":
                with torch.no_grad():
                    compiled(example)
            else:
                nt_xent(compiled(example)).backward()
            compile_seconds[mode] = time.perf_counter() - start
            models[f"compiled-{mode}"] = compiled
    n_params = sum(p.numel() for p in fast.parameters())
    print(f"\n== config {name!r}: {n_params:,} parameters; {config}")

    inference = {}
    for label, model in models.items():
        if label == "compiled-train":
            continue
        run = inference_call(model, patches)
        run()  # warm-up
        inference[label.replace("-eval", "")] = run
    timings = best_of(inference, args.repeats)
    print(f"inference, {args.patches} patches of {PATCH_POINTS} points per call (best of {args.repeats})")
    base_wall = timings["literal"][0]
    for label, (wall, cpu) in timings.items():
        print(
            f"  {label:10s} {args.patches / wall:8.1f} patches/s   {wall / base_wall:7.3f} x literal time"
            f"   cpu {cpu / args.patches * 1e3:7.2f} ms/patch"
        )

    training = {}
    for label, model in models.items():
        if label == "compiled-eval":
            continue
        step = training_step(model, views)
        step()  # warm-up
        training[label.replace("-train", "")] = step
    timings = best_of(training, args.repeats)
    print(f"training, NT-Xent step over {args.pairs} view pairs (forward + backward + Adam)")
    base_wall = timings["literal"][0]
    for label, (wall, cpu) in timings.items():
        print(
            f"  {label:10s} {args.pairs / wall:8.2f} pairs/s     {base_wall / wall:7.1f} x literal"
            f"   cpu {cpu / args.pairs * 1e3:7.1f} ms/pair"
        )
    for mode, seconds in compile_seconds.items():
        print(f"  (torch.compile of the {mode} graph took {seconds:.0f} s, excluded above)")

    sample = surface_patches(8, PATCH_POINTS, rng)
    for dtype in (torch.float32, torch.float64):
        diff = max_difference(config, sample, dtype)
        print(
            f"max |fast - literal| {str(dtype).removeprefix('torch.'):8s} z eval {diff['eval']:.2e}"
            f"  z train {diff['train']:.2e}  grad {diff['grad']:.2e}"
            f" (largest grad {diff['grad_scale']:.2e})"
        )


def bench_descriptor_head(args: argparse.Namespace, rng: np.random.Generator) -> None:
    """The descriptor head against the fast VN-DGCNN, in one run (module notes)."""
    torch.manual_seed(0)
    models: dict[str, torch.nn.Module] = {
        "vn-fast": PatchEncoder(EncoderConfig()),
        "descriptor": DescriptorHead(),
    }
    patches = torch.as_tensor(surface_patches(args.patches, PATCH_POINTS, rng))
    views = torch.as_tensor(surface_patches(2 * args.pairs, PATCH_POINTS, rng))
    for label, model in models.items():
        print(f"\n== {label}: {sum(p.numel() for p in model.parameters()):,} parameters")
    inference = {label: inference_call(model, patches) for label, model in models.items()}
    training = {label: training_step(model, views) for label, model in models.items()}
    for function in (*inference.values(), *training.values()):
        function()  # warm-up
    for title, functions, count, unit in (
        (f"inference, {args.patches} patches of {PATCH_POINTS} points per call", inference,
         args.patches, "patches/s"),
        (f"training, NT-Xent step over {args.pairs} view pairs", training, args.pairs, "pairs/s"),
    ):  # fmt: skip
        timings = best_of(functions, args.repeats)
        print(f"{title} (best of {args.repeats})")
        base_wall = timings["vn-fast"][0]
        for label, (wall, cpu) in timings.items():
            print(
                f"  {label:10s} {count / wall:9.1f} {unit}   {base_wall / wall:7.1f} x vn-fast"
                f"   cpu {cpu / count * 1e3:7.2f} ms each"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--configs", default="fast,paper", help="comma-separated: fast, paper, descriptor"
    )
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--patches", type=int, default=32, help="patches per inference call")
    parser.add_argument("--pairs", type=int, default=16, help="view pairs per training step")
    parser.add_argument(
        "--compile", action="store_true", help="also time torch.compile (slow to build)"
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads, "
        f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', 'unset')}"
    )
    rng = np.random.default_rng(0)
    for name in args.configs.split(","):
        if name.strip() == "descriptor":
            bench_descriptor_head(args, rng)
        else:
            bench_config(name.strip(), args, rng)


if __name__ == "__main__":
    main()
