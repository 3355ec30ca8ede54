$schema: "https://json-schema.org/draft/2020-12/schema"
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
        enum: [synthetic, partnet]
        default: synthetic
      root:
        type: [string, "null"]
        default: null
        description: PartNet root (folder holding data_v0 and stats) when kind is partnet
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
        type: integer
        minimum: 1
        default: 6
      seed:
        type: integer
        minimum: 0
        default: 0
  batching:
    type: object
    additionalProperties: false
    default: {}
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
        description: the most test shapes of one category in one detection-stage job
  sample:
    type: object
    additionalProperties: false
    default: {}
    properties:
      points:
        type: integer
        minimum: 16
        default: 16384
      centres:
        type: integer
        minimum: 1
        default: 256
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
      sizes:
        type: array
        items: {type: integer, minimum: 8}
        minItems: 1
        uniqueItems: true
        default: [512, 1024, 2048]
      points_per_patch:
        type: integer
        minimum: 8
        default: 512
  views:
    type: object
    additionalProperties: false
    default: {}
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
    properties:
      patches: {type: integer, minimum: 2, default: 32}
      size: {type: integer, minimum: 8, default: 1024}
      restarts: {type: integer, minimum: 1, default: 30}
      max_iter: {type: integer, minimum: 1, default: 100}
      method: {type: string, enum: [fast, literal], default: fast}
      seed: {type: integer, minimum: 0, default: 0}
      row_block:
        type: integer
        minimum: 1
        default: 4
        description: rows computed between two saves of the partial matrix
  annotate:
    type: object
    additionalProperties: false
    default: {}
    properties:
      points_per_part: {type: integer, minimum: 16, default: 1024}
      max_parts: {type: integer, minimum: 2, default: 30}
      seed: {type: integer, minimum: 0, default: 0}
      delta_sym:
        type: object
        default: {}
        additionalProperties: {type: [number, "null"], exclusiveMinimum: 0}
        description: per category (as in dataset.categories); missing or null = calibrated (synthetic only)
      calibration_grid:
        type: object
        additionalProperties: false
        default: {}
        properties:
          start: {type: number, exclusiveMinimum: 0, default: 0.0005}
          stop: {type: number, exclusiveMinimum: 0, default: 0.05}
          num: {type: integer, minimum: 2, default: 25}
  train:
    type: object
    additionalProperties: false
    default: {}
    properties:
      device: {type: string, enum: [auto, cpu, cuda], default: auto}
      seed: {type: integer, minimum: 0, default: 0}
      encoder: {type: string, enum: [fast, paper], default: fast}
      checkpoint_every:
        type: integer
        minimum: 1
        default: 1
        description: epochs between two resume checkpoints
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
            default: null
            description: view pairs drawn per epoch (null = all; paper 10000)
          warmup_epochs:
            type: number
            minimum: 0
            default: 0.25
            description: linear warm-up length in epochs (fractions allowed)
      symml:
        type: object
        additionalProperties: false
        default: {}
        properties:
          init: {type: string, enum: [symcl, scratch], default: symcl}
          epochs: {type: integer, minimum: 1, default: 3}
          batch_patches: {type: integer, minimum: 3, default: 16}
          batches_per_shape: {type: integer, minimum: 1, default: 2}
          shapes_per_epoch:
            type: [integer, "null"]
            minimum: 1
            default: null
            description: shapes drawn per epoch (null = all; paper 10000)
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
    properties:
      batch_size: {type: integer, minimum: 1, default: 256}
      hdbscan:
        type: object
        additionalProperties: false
        default: {}
        properties:
          min_cluster_size: {type: integer, minimum: 2, default: 4}
          min_samples: {type: integer, minimum: 1, default: 2}
          cluster_selection_epsilon: {type: number, minimum: 0, default: 0.0}
      neighbourhood: {type: number, exclusiveMinimum: 0, default: 1.5}
      refine_epsilon: {type: number, minimum: 0, default: 2.0}
      delta_sim: {type: number, exclusiveMinimum: 0, default: 0.005}
      max_regions: {type: integer, minimum: 2, default: 30}
      split_rejected: {type: boolean, default: false}
      split_cover_iou: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.5}
      grow: {type: boolean, default: true}
      grow_steps: {type: integer, minimum: 1, default: 100}
      grow_delta: {type: number, exclusiveMinimum: 0, default: 0.01}
      seed: {type: integer, minimum: 0, default: 0}
  bench:
    type: object
    additionalProperties: false
    default: {}
    properties:
      models:
        type: array
        items: {type: string, enum: [symcl, symml, untrained, descriptor, oracle]}
        minItems: 1
        uniqueItems: true
        default: [symcl, symml, untrained, descriptor, oracle]
      part_points: {type: integer, minimum: 16, default: 512}
      iou_points: {type: integer, minimum: 16, default: 4096}
      oracle_shapes: {type: integer, minimum: 0, default: 2}
      oracle_patches: {type: integer, minimum: 2, default: 32}
      sweep_points: {type: integer, minimum: 2, default: 40}
      sweep_criterion: {type: string, enum: [iou, iou_cov, pair_f1], default: iou}
      min_models_fraction: {type: number, minimum: 0, maximum: 1, default: 0.9}
      thresholds:
        type: object
        default: {}
        propertyNames: {enum: [symcl, symml, untrained, descriptor, oracle]}
        additionalProperties: {type: number, exclusiveMinimum: 0}
        description: fixed PSPSB delta_sym per model; a model left out is chosen by the sweep
      render_shapes: {type: integer, minimum: 0, default: 3}
      report_categories:
        type: array
        items: {type: string}
        minItems: 1
        default: [Chair]
        description: categories (as in dataset.categories) whose tables go into report.md
