# Patch stage: multi-size geodesic patches per shape; SymCL view pairs per training
# shape. One job per batch of shapes (common.smk).


rule patches:
    input:
        clouds=manifest_pattern("sample"),
    output:
        manifest=manifest_pattern("patches"),
    log:
        f"{LOGS}/patches/{PATCH_KEY}/{{batch}}.log",
    benchmark:
        f"{LOGS}/patches/{PATCH_KEY}/{{batch}}.benchmark.tsv"
    conda:
        ENV
    threads: batch_threads(2)
    resources:
        mem_mb=2000,
    params:
        shapes=lambda wc: shape_paths(
            batch_sids(wc), cloud=of("sample"), out=of("patches")
        ),
        patches=stage_params(config, "patches"),
        key=PATCH_KEY,
    script:
        "../scripts/patches.py"


rule views:
    input:
        clouds=manifest_pattern("sample"),
    output:
        manifest=manifest_pattern("views"),
    log:
        f"{LOGS}/views/{VIEW_KEY}/{{batch}}.log",
    benchmark:
        f"{LOGS}/views/{VIEW_KEY}/{{batch}}.benchmark.tsv"
    conda:
        ENV
    threads: batch_threads(2)
    resources:
        mem_mb=2000,
    params:
        shapes=lambda wc: shape_paths(
            batch_sids(wc), cloud=of("sample"), out=of("views")
        ),
        # The views are cut as the patches are (method, sizes, points per patch).
        patches=stage_params(config, "patches"),
        views=stage_params(config, "views"),
        key=VIEW_KEY,
    script:
        "../scripts/views.py"


rule patches_table:
    input:
        index=rules.dataset.output.index,
        patches=lambda wc: manifests("patches", sids_of(wc.category)),
        views=lambda wc: manifests("views", train_sids_of(wc.category)),
    output:
        table=f"{RUN_DIR}/patches_{{category}}.csv",
    log:
        f"{LOGS}/patches_table/{config['run']}/{{category}}.log",
    conda:
        ENV
    params:
        patches=lambda wc: {
            sid: artefact("patches", sid) for sid in sids_of(wc.category)
        },
        views=lambda wc: {
            sid: artefact("views", sid) for sid in train_sids_of(wc.category)
        },
    script:
        "../scripts/patches_table.py"
