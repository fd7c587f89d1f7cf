"""Readers of the pipeline's artifacts, shared by the stages that consume them, so that no stage
imports another stage to read its output. One module per artifact."""
