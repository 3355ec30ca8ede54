# Annotate stage (SymPartNet protocol, DESIGN §5): part clouds and part d_ICP per
# shape, delta_sym per category (given, or calibrated on train+val against the
# generator's constructed groups), ground-truth groups per shape.


rule parts:
    input:
        index=rules.dataset.output.index,
    output:
        store=f"{CACHE}/parts/{PARTS_KEY}/{{sid}}.npz",
    log:
        f"{LOGS}/parts/{PARTS_KEY}/{{sid}}.log",
    benchmark:
        f"{LOGS}/parts/{PARTS_KEY}/{{sid}}.benchmark.tsv"
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=2000,
    params:
        shape=lambda wc: f"{DATA_ROOT}/data_v0/{wc.sid}",
        # Only what the part store depends on: a changed param triggers a rerun.
        points_per_part=config["annotate"]["points_per_part"],
        max_parts=config["annotate"]["max_parts"],
        icp={k: config["icp"][k] for k in ("restarts", "max_iter", "method", "seed")},
        seed=lambda wc: shape_seed(config["annotate"]["seed"], wc.sid),
    script:
        "../scripts/parts.py"


rule delta_sym:
    input:
        stores=lambda wc: (
            []
            if given_delta_sym(wc.category) is not None
            else expand(rules.parts.output.store, sid=calibration_sids_of(wc.category))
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
        grid=config["annotate"]["calibration_grid"],
    script:
        "../scripts/delta_sym.py"


rule gt:
    input:
        parts=rules.parts.output.store,
        delta=lambda wc: expand(
            rules.delta_sym.output.choice, category=category_slug_of(wc.sid)
        ),
    output:
        record=f"{CACHE}/gt/{GT_KEY}/{{sid}}.json",
    log:
        f"{LOGS}/gt/{GT_KEY}/{{sid}}.log",
    conda:
        ENV
    params:
        category=lambda wc: SHAPE_BY_SID[wc.sid].category,
    script:
        "../scripts/gt.py"


rule annotate_table:
    input:
        index=rules.dataset.output.index,
        records=lambda wc: expand(rules.gt.output.record, sid=sids_of(wc.category)),
    output:
        table=f"{RUN_DIR}/annotate_{{category}}.csv",
    log:
        f"{LOGS}/annotate_table/{config['run']}/{{category}}.log",
    conda:
        ENV
    params:
        sids=lambda wc: sids_of(wc.category),
    script:
        "../scripts/annotate_table.py"
