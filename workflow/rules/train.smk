# train stage (in progress).
