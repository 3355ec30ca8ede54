# Detection stages per test shape and model: embed -> cluster -> verify -> grow.
# {model}: symcl, symml, untrained (encoder files of the train stage) or descriptor
# (the hand-crafted baseline, no file). Artefacts: {CACHE}/<stage>/{model}/<key>/,
# the key covering the stage's detect parameters and everything upstream.
# Benchmarks ask for DETECT_KEYS["grown"][model] paths of the test shapes.
from partsym.detect_jobs import DETECT_MODELS, checked_key, detect_stage_keys

DETECT = config["detect"]
# The ICP oracle clusters the d_ICP matrix of the first bench.oracle_patches patches
# of size icp.size (O(n^2) ICP runs, so only a subset of the patches).
ORACLE = {
    "patches": config["bench"]["oracle_patches"],
    "size": config["icp"]["size"],
    "icp": {k: config["icp"][k] for k in ("restarts", "max_iter", "method", "seed")},
}
DETECT_KEYS = detect_stage_keys(DETECT, PATCH_KEY, MODEL_KEYS, ORACLE)


wildcard_constraints:
    model="|".join(DETECT_MODELS),
    key="[0-9a-f]{10}",


rule embed:
    input:
        cloud=rules.sample.output.cloud,
        patches=rules.patches.output.store,
        model=lambda wc: ([] if wc.model == "descriptor" else [model_path(wc.model)]),
    output:
        embed=f"{CACHE}/embed/{{model}}/{{key}}/{{sid}}.npy",
    log:
        f"{LOGS}/embed/{{model}}/{{key}}/{{sid}}.log",
    benchmark:
        f"{LOGS}/embed/{{model}}/{{key}}/{{sid}}.benchmark.tsv"
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=3000,
    params:
        model=lambda wc, input: (
            "descriptor" if wc.model == "descriptor" else input.model[0]
        ),
        key=lambda wc: checked_key(DETECT_KEYS, "embed", wc),
        batch_size=DETECT["batch_size"],
    script:
        "../scripts/embed.py"


rule cluster:
    input:
        embed=lambda wc: (
            f"{CACHE}/embed/{wc.model}/{DETECT_KEYS['embed'][wc.model]}/{wc.sid}.npy"
        ),
        patches=rules.patches.output.store,
    output:
        clusters=f"{CACHE}/clusters/{{model}}/{{key}}/{{sid}}.parquet",
    log:
        f"{LOGS}/clusters/{{model}}/{{key}}/{{sid}}.log",
    benchmark:
        f"{LOGS}/clusters/{{model}}/{{key}}/{{sid}}.benchmark.tsv"
    wildcard_constraints:
        model="|".join(m for m in DETECT_MODELS if m != "oracle"),
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=2000,
    params:
        key=lambda wc: checked_key(DETECT_KEYS, "clusters", wc),
        hdbscan=DETECT["hdbscan"],
    script:
        "../scripts/cluster.py"


rule verify:
    input:
        cloud=rules.sample.output.cloud,
        patches=rules.patches.output.store,
        clusters=lambda wc: (
            f"{CACHE}/clusters/{wc.model}/{DETECT_KEYS['clusters'][wc.model]}/{wc.sid}.parquet"
        ),
    output:
        symmetries=f"{CACHE}/symmetries/{{model}}/{{key}}/{{sid}}.json",
    log:
        f"{LOGS}/symmetries/{{model}}/{{key}}/{{sid}}.log",
    benchmark:
        f"{LOGS}/symmetries/{{model}}/{{key}}/{{sid}}.benchmark.tsv"
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=2000,
    params:
        key=lambda wc: checked_key(DETECT_KEYS, "symmetries", wc),
        detect=DETECT,
    script:
        "../scripts/verify.py"


rule grow:
    input:
        cloud=rules.sample.output.cloud,
        symmetries=lambda wc: (
            f"{CACHE}/symmetries/{wc.model}/{DETECT_KEYS['symmetries'][wc.model]}/{wc.sid}.json"
        ),
    output:
        grown=f"{CACHE}/grown/{{model}}/{{key}}/{{sid}}.json",
    log:
        f"{LOGS}/grown/{{model}}/{{key}}/{{sid}}.log",
    benchmark:
        f"{LOGS}/grown/{{model}}/{{key}}/{{sid}}.benchmark.tsv"
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=2000,
    params:
        key=lambda wc: checked_key(DETECT_KEYS, "grown", wc),
        detect=DETECT,
    script:
        "../scripts/grow.py"


rule oracle_cluster:
    input:
        cloud=rules.sample.output.cloud,
        patches=rules.patches.output.store,
    output:
        clusters=f"{CACHE}/clusters/{{model}}/{{key}}/{{sid}}.parquet",
    log:
        f"{LOGS}/clusters/{{model}}/{{key}}/{{sid}}.log",
    benchmark:
        f"{LOGS}/clusters/{{model}}/{{key}}/{{sid}}.benchmark.tsv"
    wildcard_constraints:
        model="oracle",
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=2000,
    params:
        key=lambda wc: checked_key(DETECT_KEYS, "clusters", wc),
        hdbscan=DETECT["hdbscan"],
        oracle=ORACLE,
    script:
        "../scripts/oracle_cluster.py"
