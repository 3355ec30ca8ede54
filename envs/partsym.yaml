# Conda environment for `snakemake --sdm conda`. The workflow puts this
# checkout's src/ on PYTHONPATH, so partsym itself needs no install here.
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python=3.11
  - numpy
  - scipy
  - pandas
  - pyarrow
  - zarr
  - trimesh
  - pyyaml
  - jsonschema
  - matplotlib
  - tqdm
  - hdbscan
  - pytorch=2.*
  - pip
  - pip:
      - fpsample
      - potpourri3d
      - open3d
      - pymeshlab
