# SPDX-License-Identifier: BSD-3-Clause
# The README shows the example as a user copies it: without the file's licence line.
file(READ ${README} readme)
file(READ ${SNIPPET} snippet)
string(REGEX REPLACE "^// SPDX-License-Identifier: [^\n]*\n" "" snippet "${snippet}")
string(FIND "${readme}" "${snippet}" at)
if(at EQUAL -1)
  message(FATAL_ERROR "${README} does not contain ${SNIPPET} verbatim")
endif()
