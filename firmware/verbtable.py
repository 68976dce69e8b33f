"""Every verb module of the PC, imported once so that each registers its verbs in
`firmware.verbs.VERBS` (a new verb module is one more line here)."""

from firmware import (
                      ballincone,
                      calibration,
                      cylinder,
                      forcecontrol,
                      forceverbs,
                      milling,
                      tactile,
                      toolchange,
                      verbs,
)

MODULES = (verbs, forceverbs, forcecontrol, tactile, cylinder, calibration, ballincone,
           milling, toolchange)
