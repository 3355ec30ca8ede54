# Patch stage: multi-size geodesic patches per shape; SymCL view pairs per training shape.


rule patches:
    input:
        cloud=rules.sample.output.cloud,
    output:
        store=directory(f"{CACHE}/patches/{PATCH_KEY}/{{sid}}.zarr"),
    log:
        f"{LOGS}/patches/{PATCH_KEY}/{{sid}}.log",
    benchmark:
        f"{LOGS}/patches/{PATCH_KEY}/{{sid}}.benchmark.tsv"
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=2000,
    params:
        method=config["patches"]["method"],
        sizes=config["patches"]["sizes"],
        n_fps=config["patches"]["points_per_patch"],
        key=PATCH_KEY,
    script:
        "../scripts/patches.py"


rule views:
    input:
        cloud=rules.sample.output.cloud,
    output:
        store=directory(f"{CACHE}/views/{VIEW_KEY}/{{sid}}.zarr"),
    log:
        f"{LOGS}/views/{VIEW_KEY}/{{sid}}.log",
    benchmark:
        f"{LOGS}/views/{VIEW_KEY}/{{sid}}.benchmark.tsv"
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=2000,
    params:
        method=config["patches"]["method"],
        sizes=config["patches"]["sizes"],
        n_fps=config["patches"]["points_per_patch"],
        counts=config["views"]["counts"],
        offset=config["views"]["offset"],
        anisotropic=config["views"]["anisotropic"],
        reflection=config["views"]["reflection"],
        seed=lambda wc: shape_seed(config["views"]["seed"], wc.sid),
        key=VIEW_KEY,
    script:
        "../scripts/views.py"


rule patches_table:
    input:
        index=rules.dataset.output.index,
        patches=lambda wc: expand(rules.patches.output.store, sid=sids_of(wc.category)),
        views=lambda wc: expand(
            rules.views.output.store, sid=train_sids_of(wc.category)
        ),
    output:
        table=f"{RUN_DIR}/patches_{{category}}.csv",
    log:
        f"{LOGS}/patches_table/{config['run']}/{{category}}.log",
    conda:
        ENV
    params:
        sids=lambda wc: sids_of(wc.category),
        train_sids=lambda wc: train_sids_of(wc.category),
    script:
        "../scripts/patches_table.py"
