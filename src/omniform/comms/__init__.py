"""Communication between the robots: the links' loss and delay, and robots that die (docs/comms.md)."""
