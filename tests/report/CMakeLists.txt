# Tests of scripts/check-report.py, the headless-Chromium checker of `nudge demo`'s report.html.
# Nothing needs building; a missing Chromium or ChromeDriver fails these tests (never skips them).
set(report_checker ${PROJECT_SOURCE_DIR}/scripts/check-report.py)
set(report_fixtures ${CMAKE_CURRENT_SOURCE_DIR}/fixtures)
set(report_work ${CMAKE_CURRENT_BINARY_DIR}/checker)
file(MAKE_DIRECTORY ${report_work})

foreach(case good bad bad-page missing-browser)
  if(case STREQUAL "good")
    set(name GoodReportPasses)
  elseif(case STREQUAL "bad")
    set(name BadReportFails)
  elseif(case STREQUAL "bad-page")
    set(name BadReportFailsWithPageCollector)
  else()
    set(name MissingBrowserIsAnError)
  endif()
  add_test(NAME ReportChecker.${name}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_checker_test.sh ${case} ${report_checker}
                   ${report_fixtures} ${report_work})
  # One Chromium at a time: two starting together on 2 loaded cores made one exit at start.
  set_tests_properties(ReportChecker.${name} PROPERTIES TIMEOUT 120 LABELS report
                       RESOURCE_LOCK chromium)
endforeach()

# `nudge demo` as a user runs it, its outputs and its report in headless Chromium.
foreach(case run bad)
  if(case STREQUAL "run")
    set(name RunsThePipelineAndWritesACheckedReport)
  else()
    set(name BadOptionsGiveOneErrorLine)
  endif()
  add_test(NAME Demo.${name}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_demo_test.sh ${case} $<TARGET_FILE:nudge>
                   ${report_checker} ${CMAKE_CURRENT_BINARY_DIR}/demo-${case})
  set_tests_properties(Demo.${name} PROPERTIES TIMEOUT 600 LABELS report RESOURCE_LOCK chromium)
endforeach()
