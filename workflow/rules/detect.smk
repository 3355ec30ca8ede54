# Detection stages per batch of test shapes and model: embed -> cluster -> verify -> grow.
# {model}: symcl, symml, untrained (encoder files of the train stage) or descriptor
# (the hand-crafted baseline, no file). Artefacts: {CACHE}/<stage>/{model}/<key>/,
# the key covering the stage's detect parameters and everything upstream: one file
# per shape (detect_artefact) and one manifest per batch job (detect_manifests).
# The parameters of each stage (and so its key and its rule's params) come from
# partsym.workflow.keys.STAGE_PARAMS; detect.batch_size (patches per encoder call)
# is operational: embed.py reads it from snakemake.config.
from partsym.workflow.detect_jobs import DETECT_MODELS, checked_key
from partsym.workflow.keys import detect_keys

DETECT_KEYS = detect_keys(config, PATCH_KEY, MODEL_KEYS, DETECT_MODELS)


wildcard_constraints:
    model="|".join(DETECT_MODELS),
    key="[0-9a-f]{10}",


rule embed:
    input:
        upstream=detect_inputs("sample", "patches"),
        model=lambda wc: ([] if wc.model == "descriptor" else [model_path(wc.model)]),
    output:
        manifest=f"{CACHE}/embed/{{model}}/{{key}}/batches/{{batch}}.json",
    log:
        f"{LOGS}/embed/{{model}}/{{key}}/{{batch}}.log",
    benchmark:
        f"{LOGS}/embed/{{model}}/{{key}}/{{batch}}.benchmark.tsv"
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=3000,
    params:
        shapes=lambda wc: shape_paths(
            detect_sids(wc),
            cloud=of("sample"),
            patches=of("patches"),
            out=detected("embed", wc.model),
        ),
        model=lambda wc, input: (
            "descriptor" if wc.model == "descriptor" else input.model[0]
        ),
        key=lambda wc: checked_key(DETECT_KEYS, "embed", wc),
    script:
        "../scripts/embed.py"


rule cluster:
    input:
        embed=lambda wc: detect_manifests("embed", wc.model, detect_sids(wc)),
        upstream=detect_inputs("patches"),
    output:
        manifest=f"{CACHE}/clusters/{{model}}/{{key}}/batches/{{batch}}.json",
    log:
        f"{LOGS}/clusters/{{model}}/{{key}}/{{batch}}.log",
    benchmark:
        f"{LOGS}/clusters/{{model}}/{{key}}/{{batch}}.benchmark.tsv"
    wildcard_constraints:
        model="|".join(m for m in DETECT_MODELS if m != "oracle"),
    conda:
        ENV
    threads: batch_threads(2, detect_sids)
    resources:
        mem_mb=2000,
    params:
        shapes=lambda wc: shape_paths(
            detect_sids(wc),
            embed=detected("embed", wc.model),
            patches=of("patches"),
            out=detected("clusters", wc.model),
        ),
        key=lambda wc: checked_key(DETECT_KEYS, "clusters", wc),
        hdbscan=stage_params(config, "cluster"),
    script:
        "../scripts/cluster.py"


rule verify:
    input:
        upstream=detect_inputs("sample", "patches"),
        clusters=lambda wc: detect_manifests("clusters", wc.model, detect_sids(wc)),
    output:
        manifest=f"{CACHE}/symmetries/{{model}}/{{key}}/batches/{{batch}}.json",
    log:
        f"{LOGS}/symmetries/{{model}}/{{key}}/{{batch}}.log",
    benchmark:
        f"{LOGS}/symmetries/{{model}}/{{key}}/{{batch}}.benchmark.tsv"
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=2000,
    params:
        shapes=lambda wc: shape_paths(
            detect_sids(wc),
            cloud=of("sample"),
            patches=of("patches"),
            clusters=detected("clusters", wc.model),
            out=detected("symmetries", wc.model),
        ),
        key=lambda wc: checked_key(DETECT_KEYS, "symmetries", wc),
        verify=stage_params(config, "verify"),
    script:
        "../scripts/verify.py"


rule grow:
    input:
        upstream=detect_inputs("sample"),
        symmetries=lambda wc: detect_manifests("symmetries", wc.model, detect_sids(wc)),
    output:
        manifest=f"{CACHE}/grown/{{model}}/{{key}}/batches/{{batch}}.json",
    log:
        f"{LOGS}/grown/{{model}}/{{key}}/{{batch}}.log",
    benchmark:
        f"{LOGS}/grown/{{model}}/{{key}}/{{batch}}.benchmark.tsv"
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=2000,
    params:
        shapes=lambda wc: shape_paths(
            detect_sids(wc),
            cloud=of("sample"),
            symmetries=detected("symmetries", wc.model),
            out=detected("grown", wc.model),
        ),
        key=lambda wc: checked_key(DETECT_KEYS, "grown", wc),
        grow=stage_params(config, "grow"),
    script:
        "../scripts/grow.py"


rule oracle_cluster:
    input:
        upstream=detect_inputs("sample", "patches"),
    output:
        manifest=f"{CACHE}/clusters/{{model}}/{{key}}/batches/{{batch}}.json",
    log:
        f"{LOGS}/clusters/{{model}}/{{key}}/{{batch}}.log",
    benchmark:
        f"{LOGS}/clusters/{{model}}/{{key}}/{{batch}}.benchmark.tsv"
    wildcard_constraints:
        model="oracle",
    conda:
        ENV
    threads: 2
    resources:
        mem_mb=2000,
    params:
        shapes=lambda wc: shape_paths(
            detect_sids(wc),
            cloud=of("sample"),
            patches=of("patches"),
            out=detected("clusters", wc.model),
        ),
        key=lambda wc: checked_key(DETECT_KEYS, "clusters", wc),
        oracle=stage_params(config, "oracle_cluster"),
    script:
        "../scripts/oracle_cluster.py"
