# A simulation state, as SetSimulationState takes it and GetSimulationState returns it.

uint8 STATE_STOPPED          = 0           # paused at the initial state
uint8 STATE_PLAYING          = 1
uint8 STATE_PAUSED           = 2
uint8 STATE_QUITTING         = 3           # the simulator is closing
uint8 STATE_NO_WORLD         = 4           # no world loaded
uint8 STATE_LOADING_WORLD    = 5           # a world is loading

uint8 state
