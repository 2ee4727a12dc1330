// The evidence of a result (docs/config.md [evidence]): the frames it was measured from, as a
// capture (docs/capture-format.md), and the result as published, in result.json, in
// DIR/seq-NNNNNNNN. `palvol measure DIR` measures it again and `palvol measure --report` draws its
// pictures on any workstation; the box keeps no drawing code. Only the newest `keep` stay.
#pragma once

#include "config.hpp"
#include "journal.hpp"

#include "palvol/hal/capture.hpp"
#include "palvol/pipeline/pipeline.hpp"

namespace palvol::daemon {

// Runs after the result is published (it is evidence, not part of the result), allocates and
// takes ~0.1-0.3 s of PNG encoding; a failure is logged and changes nothing else.
void write_evidence(const EvidenceSettings& ev, const JournalRecord& r, const Capture& capture, const Measurement& m);

}  // namespace palvol::daemon
