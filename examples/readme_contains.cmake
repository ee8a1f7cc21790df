# SPDX-License-Identifier: BSD-3-Clause
file(READ ${README} readme)
file(READ ${SNIPPET} snippet)
string(FIND "${readme}" "${snippet}" at)
if(at EQUAL -1)
  message(FATAL_ERROR "${README} does not contain ${SNIPPET} verbatim")
endif()
