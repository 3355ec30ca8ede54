# Train stage: the SymCL and SymML encoders and the untrained baseline, one file each
# per config. Resume checkpoints live in checkpoints/ beside the declared outputs,
# so a killed job continues from its last epoch with --rerun-incomplete.
# Validation: retrieval metrics on the val split's ICP matrices, whose patch clouds
# are rebuilt from the cloud and patch stores.

TRAIN_SIDS = split_sids("train")
VAL_SIDS = split_sids("val")


rule train_symcl:
    input:
        views=expand(rules.views.output.store, sid=TRAIN_SIDS),
        val_clouds=expand(rules.sample.output.cloud, sid=VAL_SIDS),
        val_patches=expand(rules.patches.output.store, sid=VAL_SIDS),
        val_icp=expand(rules.icp.output.store, sid=VAL_SIDS),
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
        train=config["train"],
    script:
        "../scripts/train_symcl.py"


rule train_symml:
    input:
        clouds=expand(rules.sample.output.cloud, sid=TRAIN_SIDS),
        patches=expand(rules.patches.output.store, sid=TRAIN_SIDS),
        icp=expand(rules.icp.output.store, sid=TRAIN_SIDS),
        val_clouds=expand(rules.sample.output.cloud, sid=VAL_SIDS),
        val_patches=expand(rules.patches.output.store, sid=VAL_SIDS),
        val_icp=expand(rules.icp.output.store, sid=VAL_SIDS),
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
        train=config["train"],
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
        train=config["train"],
    script:
        "../scripts/untrained_model.py"
