# Train stage: the SymCL and SymML encoders and the untrained baseline, one file each
# per config. Resume checkpoints live in checkpoints/ beside the declared outputs,
# so a killed job continues from its last epoch with --rerun-incomplete.
# Validation: retrieval metrics on the val split's ICP matrices, whose patch clouds
# are rebuilt from the cloud and patch stores.

TRAIN_SIDS = split_sids("train")
VAL_SIDS = split_sids("val")


VAL_INPUTS = (
    manifests("sample", VAL_SIDS)
    + manifests("patches", VAL_SIDS)
    + manifests("icp", VAL_SIDS)
)
VAL_SHAPES = shape_paths(
    VAL_SIDS, cloud=of("sample"), patches=of("patches"), icp=of("icp")
)


# train.mix: the other dataset's train split (files in its own cache; empty lists
# without it).
MIX_SHAPES = [
    ShapePaths(
        sid,
        cloud=mix_artefact("sample", sid),
        patches=mix_artefact("patches", sid),
        icp=mix_artefact("icp", sid),
    )
    for sid in MIX_TRAIN_SIDS
]


rule train_symcl:
    input:
        views=manifests("views", TRAIN_SIDS),
        mix=MIX_PATHS["views"],
        validation=VAL_INPUTS,
    output:
        encoder=model_path("symcl"),
        train_log=os.path.join(
            os.path.dirname(model_path("symcl")), "train_log.parquet"
        ),
    log:
        f"{LOGS}/train/symcl/{SYMCL_KEY}.log",
    benchmark:
        f"{LOGS}/train/symcl/{SYMCL_KEY}.benchmark.tsv"
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=4000,
    params:
        views=[artefact("views", s) for s in TRAIN_SIDS] + MIX_PATHS["views"],
        validation=VAL_SHAPES,
        train=stage_params(config, "symcl"),
    script:
        "../scripts/train_symcl.py"


rule train_symml:
    input:
        train=(
            manifests("sample", TRAIN_SIDS)
            + manifests("patches", TRAIN_SIDS)
            + manifests("icp", TRAIN_SIDS)
        ),
        mix=MIX_PATHS["sample"] + MIX_PATHS["patches"] + MIX_PATHS["icp"],
        validation=VAL_INPUTS,
        init=(
            [model_path("symcl")]
            if config["train"]["symml"]["init"] == "symcl"
            else []
        ),
    output:
        encoder=model_path("symml"),
        train_log=os.path.join(
            os.path.dirname(model_path("symml")), "train_log.parquet"
        ),
    log:
        f"{LOGS}/train/symml/{SYMML_KEY}.log",
    benchmark:
        f"{LOGS}/train/symml/{SYMML_KEY}.benchmark.tsv"
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=4000,
    params:
        shapes=shape_paths(
            TRAIN_SIDS, cloud=of("sample"), patches=of("patches"), icp=of("icp")
        )
        + MIX_SHAPES,
        validation=VAL_SHAPES,
        train=stage_params(config, "symml"),
    script:
        "../scripts/train_symml.py"


rule untrained_model:
    output:
        encoder=model_path("untrained"),
    log:
        f"{LOGS}/train/untrained/{UNTRAINED_KEY}.log",
    conda:
        ENV
    resources:
        mem_mb=1000,
    params:
        train=stage_params(config, "untrained"),
    script:
        "../scripts/untrained_model.py"
