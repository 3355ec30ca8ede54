# Dataset stage: generate (synthetic), build (furniture) or index (PartNet) the dataset.


rule dataset:
    output:
        index=f"{DATA_DIR}/index.parquet",
    log:
        f"{LOGS}/dataset/{DATA_KEY}.log",
    conda:
        ENV
    params:
        dataset=stage_params(config, "data"),
        root=DATA_ROOT,
    script:
        "../scripts/dataset.py"
