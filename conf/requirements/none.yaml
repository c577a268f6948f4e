# No requirements to verify
name: none
entries: []
