# annotate stage (in progress).
