# bench stage (in progress).
