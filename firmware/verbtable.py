"""Every verb module of the PC, imported once so that each registers its verbs in
`firmware.verbs.VERBS` (a new verb module is one more line here)."""

from firmware import forcecontrol, forceverbs, tactile, verbs

MODULES = (verbs, forceverbs, forcecontrol, tactile)
