"""io/urdf"""
