# Runs a 3-rank reconstruction in which rank 1 fails at once
# (NEB_TEST_FAIL_RANK): mpiexec must return non-zero, within the timeout,
# with the failing rank's one-line message, and leave no output file.
file(MAKE_DIRECTORY ${WORK})
execute_process(COMMAND ${EXE} phantom ball --size 12 -o ${WORK}/ball.nrrd RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "phantom failed")
endif()
file(WRITE ${WORK}/views.json "{\"volume\":{\"size\":[12,12,12]},\"views\":[{\"image\":\"p.fits\",\"direction\":[0,0,-1],\"up\":[0,1,0]}]}")
execute_process(COMMAND ${EXE} project ${WORK}/ball.nrrd --views-file ${WORK}/views.json --out-dir ${WORK})
file(REMOVE ${WORK}/out.nrrd)
execute_process(
  COMMAND ${CMAKE_COMMAND} -E env NEB_TEST_FAIL_RANK=1
          ${MPIEXEC} -np 3 --oversubscribe --allow-run-as-root ${EXE} reconstruct --views-file ${WORK}/views.json
          -o ${WORK}/out.nrrd --iterations 200 -q
  RESULT_VARIABLE rc ERROR_VARIABLE err TIMEOUT 100)
if(rc EQUAL 0 OR rc MATCHES "timeout")
  message(FATAL_ERROR "a failing rank did not stop the run: ${rc}")
endif()
if(NOT err MATCHES "nebula3d \\(rank 1 of 3\\): failure injected")
  message(FATAL_ERROR "missing the failing rank's message: ${err}")
endif()
if(EXISTS ${WORK}/out.nrrd)
  message(FATAL_ERROR "a failed run left an output file")
endif()
message(STATUS "failing rank stopped the run: ${rc}")
