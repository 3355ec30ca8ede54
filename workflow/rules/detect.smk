# Detection stages per batch of test shapes and model: embed -> cluster -> verify -> grow.
# {model}: symcl, symml, untrained (encoder files of the train stage) or descriptor
# (the hand-crafted baseline, no file). Artefacts: {CACHE}/<stage>/{model}/<key>/,
# the key covering the stage's detect parameters and everything upstream: one file
# per shape (detect_artefact) and one manifest per batch job (detect_manifests).
from partsym.workflow.detect_jobs import DETECT_MODELS, checked_key, detect_stage_keys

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
        # (sid, cloud, patch store, embeddings) per shape
        shapes=lambda wc: [
            (
                sid,
                artefact("sample", sid),
                artefact("patches", sid),
                detect_artefact("embed", wc.model, sid),
            )
            for sid in detect_sids(wc)
        ],
        model=lambda wc, input: (
            "descriptor" if wc.model == "descriptor" else input.model[0]
        ),
        key=lambda wc: checked_key(DETECT_KEYS, "embed", wc),
        batch_size=DETECT["batch_size"],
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
        # (sid, embeddings, patch store, clusters) per shape
        shapes=lambda wc: [
            (
                sid,
                detect_artefact("embed", wc.model, sid),
                artefact("patches", sid),
                detect_artefact("clusters", wc.model, sid),
            )
            for sid in detect_sids(wc)
        ],
        key=lambda wc: checked_key(DETECT_KEYS, "clusters", wc),
        hdbscan=DETECT["hdbscan"],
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
        # (sid, cloud, patch store, clusters, symmetries) per shape
        shapes=lambda wc: [
            (
                sid,
                artefact("sample", sid),
                artefact("patches", sid),
                detect_artefact("clusters", wc.model, sid),
                detect_artefact("symmetries", wc.model, sid),
            )
            for sid in detect_sids(wc)
        ],
        key=lambda wc: checked_key(DETECT_KEYS, "symmetries", wc),
        detect=DETECT,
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
        # (sid, cloud, symmetries, grown regions) per shape
        shapes=lambda wc: [
            (
                sid,
                artefact("sample", sid),
                detect_artefact("symmetries", wc.model, sid),
                detect_artefact("grown", wc.model, sid),
            )
            for sid in detect_sids(wc)
        ],
        key=lambda wc: checked_key(DETECT_KEYS, "grown", wc),
        detect=DETECT,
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
        # (sid, cloud, patch store, clusters) per shape
        shapes=lambda wc: [
            (
                sid,
                artefact("sample", sid),
                artefact("patches", sid),
                detect_artefact("clusters", wc.model, sid),
            )
            for sid in detect_sids(wc)
        ],
        key=lambda wc: checked_key(DETECT_KEYS, "clusters", wc),
        hdbscan=DETECT["hdbscan"],
        oracle=ORACLE,
    script:
        "../scripts/oracle_cluster.py"
