# detect stage (in progress).
