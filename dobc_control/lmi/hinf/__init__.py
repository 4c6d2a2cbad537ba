"""lmi/hinf"""
