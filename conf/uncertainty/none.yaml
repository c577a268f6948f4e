# No dispersions: every case is the nominal one
name: none
description: no dispersions
