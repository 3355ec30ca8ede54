# Shared definitions: cache keys, paths, the shape list (known at parse time).
import os
import sys

from snakemake.exceptions import WorkflowError

# Scripts import partsym from this checkout, also inside conda envs and cluster jobs
# (which inherit the environment of the Snakemake process that parsed this file).
SRC_DIR = os.path.join(workflow.basedir, "src")
os.environ.update(
    PYTHONPATH=os.pathsep.join(p for p in (SRC_DIR, os.environ.get("PYTHONPATH")) if p)
)
sys.path.insert(0, SRC_DIR)

from partsym.datasets.index import category_slug, plan_dataset  # noqa: E402
from partsym.errors import InputError  # noqa: E402
from partsym.provenance import derive_seed, stage_key  # noqa: E402

ENV = "../../envs/partsym.yaml"
RUN_DIR = "results" if config["run"] == "default" else f"results/{config['run']}"
CACHE = "results/cache"
LOGS = "results/logs"

DATA_KEY = stage_key("data", config["dataset"])
SAMPLE_KEY = stage_key("sample", config["sample"], DATA_KEY)
PATCH_KEY = stage_key("patches", config["patches"], SAMPLE_KEY)
VIEW_KEY = stage_key("views", config["views"], PATCH_KEY)
# row_block only decides how often progress is saved, not the result.
ICP_KEY = stage_key(
    "icp", {k: v for k, v in config["icp"].items() if k != "row_block"}, PATCH_KEY
)

# Part clouds and the part x part d_ICP matrix of every shape (annotate stage);
# shapes with more than max_parts parts are skipped, so max_parts belongs here.
PARTS_KEY = stage_key(
    "parts",
    {k: config["annotate"][k] for k in ("points_per_part", "max_parts", "seed")}
    | {
        "icp": {k: config["icp"][k] for k in ("restarts", "max_iter", "method", "seed")}
    },
    DATA_KEY,
)
# Ground-truth groups: the thresholds (given or calibrated) decide them.
GT_KEY = stage_key(
    "gt",
    {k: config["annotate"][k] for k in ("delta_sym", "calibration_grid")},
    PARTS_KEY,
)
# Encoders. Validation reads the val split's ICP matrices, so ICP_KEY is upstream of both.
TRAIN_COMMON = {
    k: config["train"][k] for k in ("device", "seed", "encoder", "checkpoint_every")
}
SYMCL_KEY = stage_key(
    "symcl", TRAIN_COMMON | {"symcl": config["train"]["symcl"]}, VIEW_KEY + ICP_KEY
)
SYMML_KEY = stage_key(
    "symml",
    TRAIN_COMMON | {"symml": config["train"]["symml"]},
    ICP_KEY + (SYMCL_KEY if config["train"]["symml"]["init"] == "symcl" else ""),
)
UNTRAINED_KEY = stage_key(
    "untrained", {k: TRAIN_COMMON[k] for k in ("seed", "encoder")}
)
MODEL_KEYS = {"symcl": SYMCL_KEY, "symml": SYMML_KEY, "untrained": UNTRAINED_KEY}


def model_path(name):
    """The encoder file of a trained (or untrained) model of this config."""
    return f"{CACHE}/models/{name}/{MODEL_KEYS[name]}/encoder.pt"


if len(config["views"]["counts"]) != len(config["patches"]["sizes"]):
    raise WorkflowError("views.counts needs one entry per patches.sizes entry")
if config["icp"]["size"] not in config["patches"]["sizes"]:
    raise WorkflowError("icp.size must be one of patches.sizes")
if config["icp"]["patches"] > config["sample"]["centres"]:
    raise WorkflowError("icp.patches may not exceed sample.centres")
if max(config["patches"]["sizes"]) > config["sample"]["points"]:
    raise WorkflowError("patches.sizes may not exceed sample.points")

if config["dataset"]["kind"] != "synthetic":
    missing = [
        c
        for c in config["dataset"]["categories"]
        if config["annotate"]["delta_sym"].get(c) is None
    ]
    if missing:
        raise WorkflowError(
            f"annotate.delta_sym must be given for {missing}: without the generator's "
            "constructed groups the ground-truth threshold cannot be calibrated"
        )

DATA_DIR = f"{CACHE}/data/{DATA_KEY}"
if config["dataset"]["kind"] == "synthetic":
    DATA_ROOT = f"{DATA_DIR}/root"
else:
    DATA_ROOT = config["dataset"]["root"]

try:
    SHAPES = plan_dataset(config["dataset"])
except InputError as error:
    raise WorkflowError(f"dataset: {error}")
SHAPE_BY_SID = {s.sid: s for s in SHAPES}
CATEGORY_BY_SLUG = {category_slug(c): c for c in config["dataset"]["categories"]}


wildcard_constraints:
    sid="[A-Za-z0-9_.-]+",
    category="[a-z0-9_]+",


def sids_of(category_slug_name, splits=None):
    """Shape ids of a category (given as its slug), optionally of some splits."""
    if category_slug_name not in CATEGORY_BY_SLUG:
        raise WorkflowError(
            f"unknown category {category_slug_name!r}; configured: {sorted(CATEGORY_BY_SLUG)}"
        )
    category = CATEGORY_BY_SLUG[category_slug_name]
    return [
        s.sid
        for s in SHAPES
        if s.category == category and (splits is None or s.split in splits)
    ]


def train_sids_of(category_slug_name):
    return sids_of(category_slug_name, splits=("train",))


def shape_seed(seed, sid):
    return derive_seed(seed, sid)


def split_sids(*splits):
    """Shape ids of every configured category in the given splits."""
    return [s.sid for s in SHAPES if s.split in splits]


def icp_sids_of(category_slug_name):
    """Shapes with a patch ICP matrix: train (SymML supervision) and val (validation)."""
    return sids_of(category_slug_name, splits=("train", "val"))


def test_sids_of(category_slug_name):
    return sids_of(category_slug_name, splits=("test",))


def calibration_sids_of(category_slug_name):
    """Thresholds are chosen on these shapes, never on the test split."""
    return sids_of(category_slug_name, splits=("train", "val"))


def category_slug_of(sid):
    return category_slug(SHAPE_BY_SID[sid].category)


def given_delta_sym(category_slug_name):
    """The configured delta_sym of a category, or None (calibrate it)."""
    return config["annotate"]["delta_sym"].get(CATEGORY_BY_SLUG[category_slug_name])


# ------------------------------------------------------------- benchmark inputs
ENCODER_MODELS = [m for m in config["bench"]["models"] if m in MODEL_KEYS]


def bench_entries(category_slug_name, splits):
    """(sid, split, part store, gt record) of a category's shapes in ``splits``."""
    return [
        (
            s,
            SHAPE_BY_SID[s].split,
            expand(rules.parts.output.store, sid=s)[0],
            expand(rules.gt.output.record, sid=s)[0],
        )
        for s in sids_of(category_slug_name, splits=splits)
    ]


def bench_inputs(category_slug_name, splits):
    entries = bench_entries(category_slug_name, splits)
    return [e[2] for e in entries] + [e[3] for e in entries]


DETECTION_STAGE = "grown" if config["detect"]["grow"] else "symmetries"


def psb_test_sids(category_slug_name, model):
    """Test shapes a model is evaluated on: all, or the first few for the ICP oracle."""
    sids = test_sids_of(category_slug_name)
    return sids[: config["bench"]["oracle_shapes"]] if model == "oracle" else sids


def psb_entries(category_slug_name):
    """Model -> (sid, cloud, part store, gt record, detection record) per test shape."""
    return {
        model: [
            (
                sid,
                expand(rules.sample.output.cloud, sid=sid)[0],
                expand(rules.parts.output.store, sid=sid)[0],
                expand(rules.gt.output.record, sid=sid)[0],
                f"{CACHE}/{DETECTION_STAGE}/{model}/{DETECT_KEYS[DETECTION_STAGE][model]}/{sid}.json",
            )
            for sid in psb_test_sids(category_slug_name, model)
        ]
        for model in config["bench"]["models"]
    }


REPORT_SLUGS = [category_slug(c) for c in config["bench"]["report_categories"]]


def report_categories():
    """Per report category: its tables and the shapes to render."""
    entries = {}
    for slug in REPORT_SLUGS:
        detections = psb_entries(slug)
        renders = []
        for sid in test_sids_of(slug)[: config["bench"]["render_shapes"]]:
            paths = {
                m: e[4] for m, rows in detections.items() for e in rows if e[0] == sid
            }
            renders.append(
                (
                    sid,
                    expand(rules.sample.output.cloud, sid=sid)[0],
                    expand(rules.gt.output.record, sid=sid)[0],
                    paths,
                )
            )
        entries[CATEGORY_BY_SLUG[slug]] = {
            "pspsb": f"{RUN_DIR}/pspsb_{slug}.csv",
            "psb": f"{RUN_DIR}/psb_{slug}.csv",
            "sweeps": f"{RUN_DIR}/pspsb_sweeps_{slug}.csv",
            "renders": renders,
        }
    return entries
