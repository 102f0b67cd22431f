"""Real time: the microphone or a playing file drives the face as the sound is heard.

- :mod:`~lipmotion.live.sources`: audio in (microphone through PortAudio, a file as a stream),
  device listing and selection;
- :mod:`~lipmotion.live.resample`: the 2-ms resampler for device rates other than 11,025 Hz;
- :mod:`~lipmotion.live.clock`: the output device's clock (which sample is heard now);
- :mod:`~lipmotion.live.loop`: the audio path (analysis -> causal mapping -> mouth) and the
  live loop that feeds the sinks;
- :mod:`~lipmotion.live.playback`: ``play``: a file played and animated on the device clock;
- :mod:`~lipmotion.live.window`: the OpenGL window with the fps and latency overlay;
- :mod:`~lipmotion.live.osc`: ARKit weights over the VMC protocol (OSC/UDP);
- :mod:`~lipmotion.live.websocket`: per-frame JSON to any number of WebSocket clients;
- :mod:`~lipmotion.live.app`: ``run_live`` / ``run_play``, what ``lipmotion live`` and
  ``lipmotion play`` call.

Nothing here is imported by ``import lipmotion``; sounddevice, glfw, python-osc and
websockets (the ``live`` extra) are needed only by the parts that use them.
"""
