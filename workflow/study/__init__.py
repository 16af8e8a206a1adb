"""The study file: its schema (:mod:`workflow.study.schema`: every field with its type, default,
unit, check and meaning; ``python -m workflow.study.schema FILE.md`` regenerates the field
table between the schema markers of FILE.md), the vessels' bin names
(:mod:`workflow.study.shapes`: the cone's and the silo's, ``SILO_DIMS``) and its validation and
expansion into tasks (:mod:`workflow.study.study`: ``load_study``, ``Study``, ``Task``,
names, hashes and seeds)."""
