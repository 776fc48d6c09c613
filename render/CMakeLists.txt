# GL-free scene and the GL renderer (see issue 4).
