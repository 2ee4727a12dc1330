// The evidence of a result (docs/config.md [evidence]): the frames it was measured from, as a
// capture (docs/capture-format.md), the pictures a person reads it by (each camera's depth view
// and the top view, palvol/report/picture.hpp) and the result as published, in result.json, in
// DIR/seq-NNNNNNNN. `palvol measure DIR` measures it again on any workstation. Only the newest
// `keep` stay.
#pragma once

#include "config.hpp"
#include "journal.hpp"

#include "palvol/hal/capture.hpp"
#include "palvol/pipeline/pipeline.hpp"

namespace palvol::daemon {

// Runs after the result is published (it is evidence, not part of the result), on the daemon's
// loop between cycle steps, never inside one; allocates and takes ~0.1-0.3 s of drawing and PNG
// encoding. The pictures come from `pipeline`'s last measurement (`m`). A failure is logged and
// changes nothing else.
void write_evidence(const EvidenceSettings& ev, const JournalRecord& r, const Capture& capture, const Pipeline& pipeline,
                    const Measurement& m);

}  // namespace palvol::daemon
