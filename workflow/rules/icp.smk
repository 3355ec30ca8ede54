# ICP stage: the d_ICP matrix between FPS-chosen patches of every train and val shape,
# one job per batch of shapes (common.smk). Progress lives in {sid}.partial.zarr
# beside each shape's store and in the batch's progress journal, so a killed job
# resumes with --rerun-incomplete instead of starting over.


rule icp:
    input:
        clouds=manifest_pattern("sample"),
        patches=manifest_pattern("patches"),
    output:
        manifest=manifest_pattern("icp"),
    log:
        f"{LOGS}/icp/{ICP_KEY}/{{batch}}.log",
    benchmark:
        f"{LOGS}/icp/{ICP_KEY}/{{batch}}.benchmark.tsv"
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=2000,
    params:
        shapes=lambda wc: shape_paths(
            batch_sids(wc), cloud=of("sample"), patches=of("patches"), out=of("icp")
        ),
        # Not icp.row_block (how often progress is saved): icp.py reads it from
        # snakemake.config, so changing it reruns nothing.
        icp=stage_params(config, "icp"),
        key=ICP_KEY,
    script:
        "../scripts/icp.py"


rule icp_table:
    input:
        index=rules.dataset.output.index,
        stores=lambda wc: manifests("icp", icp_sids_of(wc.category)),
    output:
        table=f"{RUN_DIR}/icp_{{category}}.csv",
    log:
        f"{LOGS}/icp_table/{config['run']}/{{category}}.log",
    conda:
        ENV
    params:
        stores=lambda wc: {
            sid: artefact("icp", sid) for sid in icp_sids_of(wc.category)
        },
    script:
        "../scripts/icp_table.py"
