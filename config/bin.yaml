# The bin task's parameters, read after lgr2.yaml (see there).
/**:
  ros__parameters:
    task: bin
