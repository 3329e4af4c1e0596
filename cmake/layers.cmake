# The layers of abcd and what each may use: the one statement of the rule. src/CMakeLists.txt
# makes a library abcd_LAYER (alias abcd::LAYER) of each and links it to these layers;
# cmake/check-layers.cmake holds every #include in src/LAYER and include/abcd/LAYER to them
# (at every build, and as CTest's layers.includes). docs/architecture.md draws the graph.
#
# Lowest first: a layer uses only layers listed before it, so the graph has no cycle.
set(ABCD_LAYERS core protocol util can control plant canopen config daemon sim bridge programs)

# ABCD_LAYER_<layer>_PUBLIC: the layers its headers include (whoever uses the layer gets them
# too). ABCD_LAYER_<layer>_PRIVATE: the layers only its sources include.
set(ABCD_LAYER_core_PUBLIC "")  # the vocabulary (time, switches, duty) and enum name tables
set(ABCD_LAYER_protocol_PUBLIC core)  # the bus's facts: identifiers, frames, objects, names
set(ABCD_LAYER_util_PUBLIC "")  # the POSIX pieces: Fd, Reactor, clocks, signal masks
set(ABCD_LAYER_can_PUBLIC core protocol util)  # SocketCAN, libsocketcan, the signal codec
set(ABCD_LAYER_control_PUBLIC core)  # the pure controllers and what the model tells
set(ABCD_LAYER_control_PRIVATE protocol)  # the phase names
set(ABCD_LAYER_plant_PUBLIC core)  # the plant models
set(ABCD_LAYER_canopen_PUBLIC core protocol can)  # the pure CiA 301/401 master and device
set(ABCD_LAYER_config_PUBLIC core control)  # the strict YAML reader, the controller's keys
set(ABCD_LAYER_daemon_PUBLIC core protocol util can canopen control)
set(ABCD_LAYER_daemon_PRIVATE config)
set(ABCD_LAYER_sim_PUBLIC core protocol can canopen control plant)
set(ABCD_LAYER_sim_PRIVATE config daemon)  # a scenario's keys; daemon::Loop in the simulation
set(ABCD_LAYER_bridge_PUBLIC core can daemon)  # abcd's frames as signals (daemon/frames.hpp)
set(ABCD_LAYER_bridge_PRIVATE protocol util canopen config)
set(ABCD_LAYER_programs_PRIVATE can config)  # the exit-code map of the four programs

# OUT: the layers a file of LAYER may include besides its own: what the layer's library gets
# from linking, as CMake propagates it. For a header (KIND "header"), the PUBLIC layers and,
# through them, their PUBLIC layers; for a source (KIND "source") the PRIVATE ones too.
function(abcd_layer_reach layer kind out)
  set(direct ${ABCD_LAYER_${layer}_PUBLIC})
  if(kind STREQUAL "source")
    list(APPEND direct ${ABCD_LAYER_${layer}_PRIVATE})
  endif()
  set(reach "")
  set(queue ${direct})
  while(queue)
    list(POP_FRONT queue next)
    if(NOT next IN_LIST reach)
      list(APPEND reach ${next})
      list(APPEND queue ${ABCD_LAYER_${next}_PUBLIC})
    endif()
  endwhile()
  set(${out} ${reach} PARENT_SCOPE)
endfunction()

# ERRORS: what is wrong with the table itself (a layer used before it is listed, or unknown).
function(abcd_layer_table_errors out)
  set(errors "")
  set(below "")
  foreach(layer IN LISTS ABCD_LAYERS)
    foreach(used IN LISTS ABCD_LAYER_${layer}_PUBLIC ABCD_LAYER_${layer}_PRIVATE)
      if(NOT used IN_LIST below)
        list(APPEND errors "cmake/layers.cmake: ${layer} uses ${used}, which is not a layer below it")
      endif()
    endforeach()
    list(APPEND below ${layer})
  endforeach()
  set(${out} ${errors} PARENT_SCOPE)
endfunction()
