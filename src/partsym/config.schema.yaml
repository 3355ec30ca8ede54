$schema: "https://json-schema.org/draft/2020-12/schema"
# The workflow config: every key, its type and range, its default and its meaning.
# This file is the one place of the defaults. The Snakefile validates the config
# against it (workflow/schemas/config.schema.yaml is a symbolic link to this file)
# and fills in what a config leaves out; partsym.config reads the same file
# (shipped as package data) for its dataclasses, and
# partsym.detect.DEFAULT_PARAMS is its `detect` section. config/config.yaml holds only the default run's own choices;
# overlays (config/paper.yaml, config/ablations/*.yaml) override any key.
# Defaults that are constants of the method (detect.delta_sim, detect.grow_delta,
# detect.grow_steps, icp.restarts, icp.max_iter, patches.points_per_patch) equal
# those of partsym.constants; tests/test_config.py checks it.
description: partsym workflow configuration
type: object
additionalProperties: false
properties:
  run:
    type: string
    pattern: "^[A-Za-z0-9_.-]+$"
    default: default
    description: results folder of this run; "default" writes to results/, others to results/<run>/
  dataset:
    type: object
    additionalProperties: false
    default: {}
    properties:
      kind:
        type: string
        enum: [synthetic, partnet, furniture]
        default: synthetic
        description: >-
          synthetic: the embedded generator; partnet: a PartNet root (set `root`);
          furniture: artist-made models of Debian's sweethome3d-furniture, built into
          the cache (partsym.datasets.furniture, docs/furniture.md)
      root:
        type: [string, "null"]
        default: null
        description: >-
          partnet: the PartNet root (folder holding data_v0 and stats); furniture: the
          folder of the *.sh3f libraries (null: /usr/share/sweethome3d/furniture)
      categories:
        type: array
        items: {type: string}
        minItems: 1
        default: [Chair, Table, StorageFurniture, Bed, Lamp]
      splits:
        type: array
        items: {type: string, enum: [train, val, test]}
        minItems: 1
        default: [train, val, test]
      per_category:
        oneOf:
          - {type: integer, minimum: 1}
          - type: object
            minProperties: 1
            additionalProperties: {type: integer, minimum: 0}
        default: 6
        description: >-
          shapes per category (synthetic generator only): one count, or a count per
          category with "default" for the others, e.g. {Chair: 120, default: 40}
      seed:
        type: integer
        minimum: 0
        default: 0
        description: seed of the synthetic generator, or of the furniture split
  batching:
    type: object
    additionalProperties: false
    default: {}
    description: >-
      The per-shape stages run one Snakemake job per batch of shapes of one category
      and split (each shape keeps its own cached artefact); fewer, longer jobs keep
      the DAG of a large dataset small (docs/cluster.md).
    properties:
      shapes_per_job:
        type: integer
        minimum: 1
        default: 50
        description: the most shapes of one category and split in one per-shape-stage job
      detect_shapes_per_job:
        type: integer
        minimum: 1
        default: 10
        description: >-
          the most test shapes of one category in one detection-stage job (embed,
          cluster, verify, grow batch on their own: at paper scale a CPU embeds one
          shape in ~20 min)
  sample:
    type: object
    additionalProperties: false
    default: {}
    properties:
      points:
        type: integer
        minimum: 16
        default: 16384
        description: points of each shape's area-uniform cloud
      centres:
        type: integer
        minimum: 1
        default: 256
        description: FPS patch centres per cloud
      seed:
        type: integer
        minimum: 0
        default: 0
  patches:
    type: object
    additionalProperties: false
    default: {}
    properties:
      method:
        type: string
        enum: [geodesic, euclidean]
        default: geodesic
        description: geodesic (heat method) or euclidean (the paper's ablation)
      sizes:
        type: array
        items: {type: integer, minimum: 8}
        minItems: 1
        uniqueItems: true
        default: [512, 1024, 2048]
        description: patch sizes (cloud points per patch; paper 512 .. 8192)
      points_per_patch:
        type: integer
        minimum: 8
        default: 512
        description: points the encoder sees per patch (FPS of the patch; partsym.constants.PATCH_POINTS)
  views:
    type: object
    additionalProperties: false
    default: {}
    description: SymCL training view pairs, train split only
    properties:
      counts:
        type: array
        items: {type: integer, minimum: 1}
        minItems: 1
        default: [32, 16, 8]
        description: view pairs per patch size, in the order of patches.sizes
      offset: {type: boolean, default: true}
      anisotropic: {type: boolean, default: true}
      reflection: {type: boolean, default: true}
      seed: {type: integer, minimum: 0, default: 0}
  icp:
    type: object
    additionalProperties: false
    default: {}
    description: >-
      The d_ICP matrix between the first `patches` FPS centres' patches of one size,
      for every train and val shape (SymML supervision, validation). Paper: 64
      patches of 2^10.
    properties:
      patches: {type: integer, minimum: 2, default: 32}
      size: {type: integer, minimum: 8, default: 1024}
      restarts:
        type: integer
        minimum: 1
        default: 30
        description: initial matrices per d_ICP (partsym.constants.ICP_RESTARTS)
      max_iter:
        type: integer
        minimum: 1
        default: 100
        description: ICP iterations per start (partsym.constants.ICP_MAX_ITER)
      method: {type: string, enum: [fast, literal], default: fast}
      seed: {type: integer, minimum: 0, default: 0}
      row_block:
        type: integer
        minimum: 1
        default: 4
        description: >-
          rows computed between two saves of the partial matrix (how much a killed
          job loses; not a result: not in the cache key, not a rerun trigger)
  annotate:
    type: object
    additionalProperties: false
    default: {}
    description: >-
      SymPartNet protocol (docs/annotate.md): part x part d_ICP on every shape;
      ground-truth groups = connected components of d_ICP <= delta_sym on test shapes.
    properties:
      points_per_part: {type: integer, minimum: 16, default: 4096}
      max_parts:
        type: integer
        minimum: 2
        default: 30
        description: shapes with more parts are skipped
      seed: {type: integer, minimum: 0, default: 0}
      delta_sym:
        type: object
        default: {}
        additionalProperties: {type: [number, "null"], exclusiveMinimum: 0}
        description: >-
          per category (as in dataset.categories); a category left out (or null) is
          chosen on the train+val shapes: against the generator's gt_groups.json
          (synthetic), or, for real data without constructed groups (furniture,
          PartNet), at the gap of the part-pair d_ICP distribution
          (partsym.annotate.groups.gap_threshold)
      calibration_grid:
        type: object
        additionalProperties: false
        default: {}
        description: geometric grid of the delta_sym candidates of a calibration
        properties:
          start: {type: number, exclusiveMinimum: 0, default: 0.0005}
          stop: {type: number, exclusiveMinimum: 0, default: 0.05}
          num: {type: integer, minimum: 2, default: 25}
  train:
    type: object
    additionalProperties: false
    default: {}
    description: >-
      One encoder per method, trained on the train split of every configured
      category; validated on the val split's ICP matrices. Sized for ~8 min on 2 CPU
      cores (docs/training.md); config/paper.yaml has the paper's schedule.
    properties:
      device:
        type: string
        enum: [auto, cpu, cuda]
        default: auto
        description: "auto: CUDA when present"
      seed: {type: integer, minimum: 0, default: 0}
      encoder:
        type: string
        enum: [fast, paper, descriptor-mlp]
        default: fast
        description: >-
          fast: the CPU-sized VN-DGCNN; paper: the paper's VN-DGCNN; descriptor-mlp:
          a residual MLP on the hand-crafted descriptor (partsym.nn.descriptor_head),
          trained by the same SymCL / SymML losses
      checkpoint_every:
        type: integer
        minimum: 1
        default: 1
        description: epochs between two resume checkpoints
      mix:
        type: [string, "null"]
        default: null
        description: >-
          a config overlay (a path; relative paths from the repository root, e.g.
          config/bench.yaml) whose dataset's train split joins the training data of
          both encoders: its view pairs (SymCL) and patch ICP matrices (SymML), read
          from the cache where that config's own run made them (its sample, patches,
          views and icp sections must equal this config's). null: this dataset's
          train split alone
      symcl:
        type: object
        additionalProperties: false
        default: {}
        properties:
          epochs: {type: integer, minimum: 1, default: 2}
          batch_size: {type: integer, minimum: 2, default: 32}
          lr: {type: number, exclusiveMinimum: 0, default: 0.002}
          weight_decay: {type: number, minimum: 0, default: 0.0001}
          temperature: {type: number, exclusiveMinimum: 0, default: 0.1}
          pairs_per_epoch:
            type: [integer, "null"]
            minimum: 2
            default: 640
            description: >-
              view pairs drawn per epoch (null = all; paper 10000). 640 of the ~1120
              pairs of the default run keep its training within ~8 min on 2 cores.
          warmup_epochs:
            type: number
            minimum: 0
            default: 0.25
            description: "linear warm-up length in epochs (fractions allowed: warm-up steps = round(warmup_epochs * steps per epoch))"
      symml:
        type: object
        additionalProperties: false
        default: {}
        properties:
          init:
            type: string
            enum: [symcl, scratch]
            default: scratch
            description: >-
              scratch: from the seeded untrained encoder, as the paper trains SymML
              (its own model), so that it can train beside SymCL; symcl: start from
              the SymCL encoder of this config (after it)
          epochs: {type: integer, minimum: 1, default: 3}
          batch_patches: {type: integer, minimum: 3, default: 16}
          batches_per_shape: {type: integer, minimum: 1, default: 2}
          shapes_per_epoch:
            type: [integer, "null"]
            minimum: 1
            default: null
            description: shapes drawn per epoch (null = every training shape once; paper 10000)
          lr: {type: number, exclusiveMinimum: 0, default: 0.001}
          weight_decay: {type: number, minimum: 0, default: 0.0001}
          warmup_epochs:
            type: number
            minimum: 0
            default: 0.25
            description: linear warm-up length in epochs (fractions allowed)
  detect:
    type: object
    additionalProperties: false
    default: {}
    description: detection of every test shape (docs/detect.md); partsym.detect.DEFAULT_PARAMS
    properties:
      batch_size:
        type: integer
        minimum: 1
        default: 256
        description: patches per encoder call (memory only; not in the cache key, not a rerun trigger)
      hdbscan:
        type: object
        additionalProperties: false
        default: {}
        properties:
          min_cluster_size: {type: integer, minimum: 2, default: 4}
          min_samples: {type: integer, minimum: 1, default: 2}
          cluster_selection_epsilon: {type: number, minimum: 0, default: 0.0}
          scale_with_patches:
            type: boolean
            default: true
            description: >-
              true: min_cluster_size and min_samples apply at 768 patches (256
              centres, 3 sizes) and are multiplied by sqrt(patches / 768) above
              that (partsym.detect.cluster.scaled_sizes: (15, 7) at the paper's
              10,240); false: as given at every scale
          max_cluster_share:
            type: number
            exclusiveMinimum: 0
            maximum: 1
            default: 0.5
            description: >-
              a cluster holding more than this share of the patches is clustered
              again on its own patches and replaced by what that finds (ours,
              partsym.detect.cluster.cluster_distances: excess-of-mass selection
              can keep one cluster of nearly every patch, whose regions run into
              one); 1: HDBSCAN's selection as it is (the paper)
      neighbourhood:
        type: number
        exclusiveMinimum: 0
        default: 1.5
        description: >-
          patch centres closer than this many times the median nearest-centre
          geodesic spacing are neighbours when splitting a cluster into regions
      refine_epsilon:
        type: number
        minimum: 0
        default: 2.0
        description: >-
          refinement adds points within refine_epsilon * h * sqrt(s / 512) of a
          region's points (h: median point spacing; s: the patch size, whose stored
          512-point FPS sample is about that sparse), filling the sample back in
      delta_sim:
        type: number
        exclusiveMinimum: 0
        default: 0.005
        description: acceptance bound on a hypothesis's max pairwise d_ICP (paper eq. 9; partsym.constants.DELTA_SIM)
      compose_pairs:
        type: boolean
        default: true
        description: >-
          true: a pair of regions i, j > 0 of a hypothesis passes without ICP when
          the maps region 0 -> i and 0 -> j (verified by ICP) carry i onto j within
          delta_sim (an upper bound of their d_ICP, recorded in pairwise_d_icp);
          false: every pair by ICP (the paper)
      component_hypotheses:
        type: boolean
        default: true
        description: >-
          true: connected components of at least the smallest patch size whose
          d_ICP is within delta_sim are also hypotheses (copies at any scale, when
          the pieces are separate; partsym.detect.components; ours); false: the
          paper's, hypotheses from the patch clusters only
      max_regions:
        type: integer
        minimum: 2
        default: 30
        description: >-
          more regions reject the hypothesis (one of a mesh's whole pieces, from
          partsym detect: up to partsym.detect.components.MAX_PIECES, 128)
      split_rejected:
        type: boolean
        default: false
        description: >-
          true: a hypothesis rejected for its distances is split into the groups of
          its regions whose pairs are all within delta_sim (ours, docs/detect.md: more
          shapes and true groups found, lower IoU, ~2.2x the verify+grow time);
          false: the paper's rule, reject it whole
      split_fallback:
        type: boolean
        default: true
        description: >-
          partsym detect: when no hypothesis passes the paper's rule (and
          split_rejected is off), split those rejected for their distances as
          split_rejected would, rather than report nothing (docs/detect.md); the
          workflow's verify stage keeps the paper's rule and does not use it
      split_cover_iou:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.5
        description: >-
          with split_rejected: a split group is left out when a kept symmetry with at
          least as many regions matches each of its regions at this point-set IoU
      merge:
        type: boolean
        default: true
        description: >-
          merge accepted hypotheses that share a copy (regions overlapping by
          merge_overlap) or whose transforms carry each other's regions, when the
          transforms compose within delta_sim, into one symmetry holding every copy
          (ours, docs/detect.md); false: the paper's rule, every accepted hypothesis
          is its own symmetry
      merge_overlap:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.5
        description: >-
          with merge, two regions are (parts of) the same copy when this fraction of
          the smaller lies in the larger
      grow:
        type: boolean
        default: true
        description: run region growing (the benchmarks then read the grown regions)
      grow_steps:
        type: integer
        minimum: 1
        default: 100
        description: thresholds in [0, d_geo_max] (paper; partsym.constants.GROW_STEPS)
      grow_delta:
        type: number
        exclusiveMinimum: 0
        default: 0.01
        description: bound on the grown regions' max pairwise d_ICP (paper; partsym.constants.GROW_DELTA)
      grow_method:
        type: string
        enum: [consistent, paper]
        default: consistent
        description: >-
          consistent (ours): grow each region only over the points of its geodesic
          Voronoi cell whose images under the symmetry's transforms land in the other
          regions' cells, and try the largest step first; paper: the whole cells,
          largest step within grow_delta
      likenesses:
        type: string
        enum: [drop, last, keep]
        default: last
        description: >-
          partsym detect: symmetries whose copies slide along the surface or share
          one place (likenesses, partsym.detect.significance): last = report them
          after the others, marked; drop = leave them out (counted); keep = no
          test. The workflow's benchmarks do not use it
      select:
        type: boolean
        default: true
        description: >-
          partsym detect: after growing, leave out the symmetries that a higher-ranked
          one explains (inside its grown regions and mapping them onto themselves;
          partsym.detect.select); false = every grown symmetry. The workflow's
          benchmarks score every grown symmetry and do not use it
      seed:
        type: integer
        minimum: 0
        default: 0
        description: seed of the ICP restarts (verification and growing)
  bench:
    type: object
    additionalProperties: false
    default: {}
    description: the benchmark tables (docs/benchmark.md)
    properties:
      models:
        type: array
        items:
          type: string
          enum:
            - symcl
            - symml
            - untrained
            - descriptor
            - oracle
            - pretrained-symcl
            - pretrained-symml
            - pretrained-symcl-vn
            - pretrained-symml-vn
        minItems: 1
        uniqueItems: true
        default: [symcl, symml, untrained, descriptor, oracle, pretrained-symcl, pretrained-symml]
        description: >-
          models in the benchmark tables: the encoders this config trains (symcl,
          symml, untrained), the hand-crafted descriptor, the ICP oracle, and the
          package's shipped weights (pretrained-symcl, pretrained-symml: the
          descriptor heads; pretrained-symcl-vn, pretrained-symml-vn: the VN-DGCNN)
      part_points: {type: integer, minimum: 16, default: 512}
      iou_points: {type: integer, minimum: 16, default: 4096}
      oracle_shapes:
        type: integer
        minimum: 0
        default: 2
        description: >-
          PSB with the ICP oracle is O(patches^2) ICP runs: on this many test shapes
          per category, with oracle_patches patches per shape
      oracle_patches: {type: integer, minimum: 2, default: 32}
      sweep_points:
        type: integer
        minimum: 2
        default: 40
        description: >-
          delta_sym per model for PSPSB is chosen on the train+val shapes only (never
          test): candidates are this many quantiles of the calibration shapes' part
          distances plus the paper's Table 4 values
      sweep_criterion:
        type: string
        enum: [iou, iou_cov, pair_f1]
        default: iou
        description: "iou (the paper's: best IoU), iou_cov (harmonic mean of IoU and COV) or pair_f1 (pooled F1 of part pairs)"
      min_models_fraction:
        type: number
        minimum: 0
        maximum: 1
        default: 0.9
        description: "only thresholds predicting on >= this fraction of the sweep's largest #Models are eligible"
      thresholds:
        type: object
        default: {}
        propertyNames:
          enum:
            - symcl
            - symml
            - untrained
            - descriptor
            - oracle
            - pretrained-symcl
            - pretrained-symml
            - pretrained-symcl-vn
            - pretrained-symml-vn
        additionalProperties: {type: number, exclusiveMinimum: 0}
        description: >-
          fixed PSPSB delta_sym per model instead of the sweep, e.g. the paper's
          {symcl: 0.025, symml: 0.00025}; a model left out is chosen by the sweep
      render_shapes:
        type: integer
        minimum: 0
        default: 3
        description: test shapes per category rendered in the report (GT vs SymCL vs SymML)
      report_categories:
        type: array
        items: {type: string}
        minItems: 1
        default: [Chair]
        description: >-
          categories (as in dataset.categories) whose tables go into report.md (other
          categories' tables are one target away: results/psb_table.csv, ...)
