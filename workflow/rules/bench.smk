# Benchmark stage (DESIGN §5): PSPSB and PSB tables per category, one row per model.


rule pspsb:
    input:
        shapes=lambda wc: bench_inputs(wc.category, ("train", "val", "test")),
        models=[model_path(m) for m in ENCODER_MODELS],
    output:
        table=f"{RUN_DIR}/pspsb_{{category}}.csv",
        per_shape=f"{RUN_DIR}/pspsb_{{category}}.parquet",
        sweeps=f"{RUN_DIR}/pspsb_sweeps_{{category}}.csv",
    log:
        f"{LOGS}/pspsb/{config['run']}/{{category}}.log",
    benchmark:
        f"{LOGS}/pspsb/{config['run']}/{{category}}.benchmark.tsv"
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=3000,
    params:
        category=lambda wc: CATEGORY_BY_SLUG[wc.category],
        models={
            m: (model_path(m) if m in MODEL_KEYS else (None if m == "oracle" else m))
            for m in config["bench"]["models"]
        },
        calibration=lambda wc: bench_entries(wc.category, ("train", "val")),
        test=lambda wc: bench_entries(wc.category, ("test",)),
        bench=config["bench"],
    script:
        "../scripts/pspsb.py"


rule psb:
    input:
        shapes=lambda wc: [
            path
            for entries in psb_entries(wc.category).values()
            for e in entries
            for path in e[1:]
        ],
    output:
        table=f"{RUN_DIR}/psb_{{category}}.csv",
        per_shape=f"{RUN_DIR}/psb_{{category}}.parquet",
    log:
        f"{LOGS}/psb/{config['run']}/{{category}}.log",
    benchmark:
        f"{LOGS}/psb/{config['run']}/{{category}}.benchmark.tsv"
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=2000,
    params:
        category=lambda wc: CATEGORY_BY_SLUG[wc.category],
        detections=lambda wc: psb_entries(wc.category),
        grown=config["detect"]["grow"],
    script:
        "../scripts/psb.py"


rule report:
    input:
        tables=expand(
            f"{RUN_DIR}/{{bench}}_{{category}}.csv",
            bench=["pspsb", "psb"],
            category=REPORT_SLUGS,
        ),
    output:
        markdown=f"{RUN_DIR}/report.md",
        html=f"{RUN_DIR}/report.html",
    log:
        f"{LOGS}/report/{config['run']}.log",
    conda:
        ENV
    params:
        categories=report_categories(),
        logs=LOGS,
        out_dir=lambda wc, output: os.path.dirname(output.markdown) or ".",
        settings={
            "run": config["run"],
            "grow_delta": config["detect"]["grow_delta"],
            "delta_sim": config["detect"]["delta_sim"],
            "bench": config["bench"],
        },
    script:
        "../scripts/report.py"
