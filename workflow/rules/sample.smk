# Sample stage: a normalised point cloud and its FPS patch centres per shape,
# one job per batch of shapes (common.smk).


rule sample:
    input:
        index=rules.dataset.output.index,
    output:
        manifest=manifest_pattern("sample"),
    log:
        f"{LOGS}/sample/{SAMPLE_KEY}/{{batch}}.log",
    benchmark:
        f"{LOGS}/sample/{SAMPLE_KEY}/{{batch}}.benchmark.tsv"
    conda:
        ENV
    threads: batch_threads(2)
    resources:
        mem_mb=2000,
    params:
        shapes=lambda wc: shape_paths(batch_sids(wc), shape=shape_dir, out=of("sample")),
        sample=stage_params(config, "sample"),
    script:
        "../scripts/sample.py"


rule clouds_table:
    input:
        index=rules.dataset.output.index,
        clouds=lambda wc: manifests("sample", sids_of(wc.category)),
    output:
        table=f"{RUN_DIR}/clouds_{{category}}.csv",
    log:
        f"{LOGS}/clouds_table/{config['run']}/{{category}}.log",
    conda:
        ENV
    params:
        clouds=lambda wc: {sid: artefact("sample", sid) for sid in sids_of(wc.category)},
    script:
        "../scripts/clouds_table.py"
