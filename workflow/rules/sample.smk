# Sample stage: a normalised point cloud and its FPS patch centres per shape.


rule sample:
    input:
        index=rules.dataset.output.index,
    output:
        cloud=f"{CACHE}/sample/{SAMPLE_KEY}/{{sid}}.npz",
    log:
        f"{LOGS}/sample/{SAMPLE_KEY}/{{sid}}.log",
    benchmark:
        f"{LOGS}/sample/{SAMPLE_KEY}/{{sid}}.benchmark.tsv"
    conda:
        ENV
    params:
        shape=lambda wc: f"{DATA_ROOT}/data_v0/{wc.sid}",
        points=config["sample"]["points"],
        centres=config["sample"]["centres"],
        seed=lambda wc: shape_seed(config["sample"]["seed"], wc.sid),
    script:
        "../scripts/sample.py"


rule clouds_table:
    input:
        index=rules.dataset.output.index,
        clouds=lambda wc: expand(rules.sample.output.cloud, sid=sids_of(wc.category)),
    output:
        table=f"{RUN_DIR}/clouds_{{category}}.csv",
    log:
        f"{LOGS}/clouds_table/{config['run']}/{{category}}.log",
    conda:
        ENV
    params:
        sids=lambda wc: sids_of(wc.category),
    script:
        "../scripts/clouds_table.py"
