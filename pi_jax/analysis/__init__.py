"""Results of finished runs, read from their files (no jax): the report's runs, tables, claims and
curves, rliable's aggregates (`aggregate`, `aggregate_report`), the evaluation table
(`evaluation_report`), markdown tables and the generated blocks of a document. May import:
pi_jax.run.directory (how a run directory is read) and the shared modules.
"""
