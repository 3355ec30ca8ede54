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
