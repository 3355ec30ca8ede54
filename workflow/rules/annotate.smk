# Annotate stage (SymPartNet protocol, docs/design.md §5): part clouds and part d_ICP per
# shape, delta_sym per category (given, or calibrated on train+val against the
# generator's constructed groups), ground-truth groups per shape.


rule parts:
    input:
        index=rules.dataset.output.index,
    output:
        manifest=manifest_pattern("parts"),
    log:
        f"{LOGS}/parts/{PARTS_KEY}/{{batch}}.log",
    benchmark:
        f"{LOGS}/parts/{PARTS_KEY}/{{batch}}.benchmark.tsv"
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=2000,
    params:
        shapes=lambda wc: shape_paths(batch_sids(wc), shape=shape_dir, out=of("parts")),
        parts=stage_params(config, "parts"),
    script:
        "../scripts/parts.py"


rule delta_sym:
    input:
        stores=lambda wc: (
            []
            if given_delta_sym(wc.category) is not None
            else manifests("parts", calibration_sids_of(wc.category))
        ),
    output:
        choice=f"{CACHE}/gt/{GT_KEY}/delta/{{category}}.json",
    log:
        f"{LOGS}/delta_sym/{GT_KEY}/{{category}}.log",
    conda:
        ENV
    params:
        category=lambda wc: CATEGORY_BY_SLUG[wc.category],
        given=lambda wc: given_delta_sym(wc.category),
        stores=lambda wc: (
            []
            if given_delta_sym(wc.category) is not None
            else [artefact("parts", sid) for sid in calibration_sids_of(wc.category)]
        ),
        grid=stage_params(config, "gt")["calibration_grid"],
    script:
        "../scripts/delta_sym.py"


rule gt:
    input:
        parts=manifest_pattern("parts"),
        delta=lambda wc: expand(
            rules.delta_sym.output.choice, category=batch_category(wc)
        ),
    output:
        manifest=manifest_pattern("gt"),
    log:
        f"{LOGS}/gt/{GT_KEY}/{{batch}}.log",
    conda:
        ENV
    params:
        shapes=lambda wc: shape_paths(batch_sids(wc), parts=of("parts"), out=of("gt")),
        category=lambda wc: CATEGORY_BY_SLUG[batch_category(wc)],
    script:
        "../scripts/gt.py"


rule annotate_table:
    input:
        index=rules.dataset.output.index,
        records=lambda wc: manifests("gt", sids_of(wc.category)),
    output:
        table=f"{RUN_DIR}/annotate_{{category}}.csv",
    log:
        f"{LOGS}/annotate_table/{config['run']}/{{category}}.log",
    conda:
        ENV
    params:
        records=lambda wc: {sid: artefact("gt", sid) for sid in sids_of(wc.category)},
    script:
        "../scripts/annotate_table.py"
