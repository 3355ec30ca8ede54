# ICP stage: the d_ICP matrix between FPS-chosen patches of every train and val shape.
# Progress lives in {sid}.partial.zarr beside the declared output, so a killed job
# resumes with --rerun-incomplete instead of starting over.


rule icp:
    input:
        cloud=rules.sample.output.cloud,
        patches=rules.patches.output.store,
    output:
        store=directory(f"{CACHE}/icp/{ICP_KEY}/{{sid}}.zarr"),
    log:
        f"{LOGS}/icp/{ICP_KEY}/{{sid}}.log",
    benchmark:
        f"{LOGS}/icp/{ICP_KEY}/{{sid}}.benchmark.tsv"
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=2000,
    params:
        icp=config["icp"],
        key=ICP_KEY,
    script:
        "../scripts/icp.py"


rule icp_table:
    input:
        index=rules.dataset.output.index,
        stores=lambda wc: expand(rules.icp.output.store, sid=icp_sids_of(wc.category)),
    output:
        table=f"{RUN_DIR}/icp_{{category}}.csv",
    log:
        f"{LOGS}/icp_table/{config['run']}/{{category}}.log",
    conda:
        ENV
    params:
        sids=lambda wc: icp_sids_of(wc.category),
    script:
        "../scripts/icp_table.py"
