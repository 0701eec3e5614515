"""Takes as tracks (issue 12): a take's channels are its mapping targets; layering (overdub, punch,
loop passes), edits that write a new take, and the channel-take format they all write."""
